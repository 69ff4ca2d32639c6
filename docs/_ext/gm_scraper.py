"""sphinx-gallery image scraper for figures made without pyplot.

globalmatch's plotting functions return :class:`matplotlib.figure.Figure` objects that pyplot
does not manage (no global state), so sphinx-gallery's own matplotlib scraper cannot see them.
This scraper saves, after each code block, every figure that pyplot manages and every new
``Figure`` bound to a name of the example, once each.
"""

from __future__ import annotations

from typing import Any

_SEEN: dict[str, list[Any]] = {}  # example file -> figures already saved


def figures(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any], **_: Any) -> str:
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    seen = _SEEN.setdefault(str(block_vars.get("src_file", "")), [])
    found: list[Any] = [plt.figure(num) for num in plt.get_fignums()]
    found += [v for v in block_vars["example_globals"].values() if isinstance(v, Figure)]
    new = []
    for fig in found:
        if not any(fig is old for old in seen) and not any(fig is f for f in new):
            new.append(fig)
    paths = []
    for fig, path in zip(new, block_vars["image_path_iterator"]):
        fig.savefig(path, dpi=90)
        paths.append(path)
        seen.append(fig)
    plt.close("all")
    return figure_rst(paths, gallery_conf["src_dir"]) if paths else ""
