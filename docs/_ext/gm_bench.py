"""Sphinx extension: the benchmark pages, written from the benchmark scripts' JSON results.

At ``builder-inited`` it writes one page per script ``benchmarks/bench_*.py`` into
``benchmarks/generated/``: what the script measures (its docstring), how to run it, and, from
``benchmarks/results/<script>.json`` (the harness schema: ``env`` then ``tables`` of
``title``, ``columns``, ``rows``, ``notes``), the date, machine, load, peers and versions of
the run and every table with its notes. A script without a results file gets a page that says
so and how to produce it. Nothing on these pages is typed by hand.

:func:`render_page` is the whole renderer (no Sphinx needed); ``python gm_bench.py OUT_DIR``
writes the pages without a docs build.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
BENCH = REPO / "benchmarks"
RESULTS = BENCH / "results"
OUT_DIR = Path("benchmarks", "generated")


def script_summary(script: Path) -> tuple[str, str]:
    """(first line, the rest of the first paragraphs) of a script's module docstring."""
    doc = ast.get_docstring(ast.parse(script.read_text())) or script.stem
    head, _, rest = doc.strip().partition("\n")
    return head.strip(), rest.strip()


def _load_harness() -> Any:
    """``benchmarks/harness.py`` (standard library only), for its cell formatting."""
    spec = importlib.util.spec_from_file_location("gm_bench_harness", BENCH / "harness.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


HARNESS = _load_harness()


def cell(x: Any) -> str:
    """A table cell as the scripts print it (``harness.fmt``), lists and dicts as JSON,
    pipes escaped."""
    text = json.dumps(x) if isinstance(x, (list, dict)) else HARNESS.fmt(x)
    return text.replace("|", "\\|").replace("\n", " ")


def env_lines(env: dict[str, Any]) -> list[str]:
    """The run's environment as a short bullet list."""
    load = env.get("load_average")
    load_text = ", ".join(f"{x:g}" for x in load) if load else "unknown"
    end = env.get("load_average_end")
    if end:
        load_text += "; at the end: " + ", ".join(f"{x:g}" for x in end)
    versions = env.get("versions") or {}
    have = [f"{k} {v}" for k, v in versions.items() if v]
    missing = [k for k, v in versions.items() if not v]
    lines = [
        f"- date: {env.get('date', 'unknown')}",
        f"- machine: {env.get('machine', 'unknown')}, {env.get('cores', '?')} cores "
        f"({env.get('system', '')}); load average at start (1, 5, 15 min): {load_text}",
        f"- Python {env.get('python', '?')}; commit {env.get('commit') or 'unknown'}",
        f"- versions: {', '.join(have) if have else 'none recorded'}",
    ]
    if missing:
        lines.append(f"- not installed (their rows say so): {', '.join(missing)}")
    return lines


def render_table(table: dict[str, Any], level: int = 2) -> str:
    """One result table as a MyST section: heading, pipe table, notes."""
    cols = table["columns"]
    out = [f"{'#' * level} {table['title']}", ""]
    if table.get("env"):
        out += ["Measured in an earlier run than the page's header:", ""]
        if table["env"].get("command"):
            out += [f"Command: `{table['env']['command']}`", ""]
        out += [*env_lines(table["env"]), ""]
    if table["rows"]:
        out.append("| " + " | ".join(cell(c) for c in cols) + " |")
        out.append("|" + "---|" * len(cols))
        for row in table["rows"]:
            out.append("| " + " | ".join(cell(c) for c in row) + " |")
    else:
        out.append("No rows were measured.")
    if table["notes"]:
        out.append("")
        out += [f"- {cell(n)}" for n in table["notes"]]
    out.append("")
    return "\n".join(out)


def render_page(script: str, summary: tuple[str, str], doc: dict[str, Any] | None) -> str:
    """The page of one benchmark script; ``doc`` is its results file (None: not run)."""
    head, rest = summary
    out = [f"# {script}.py", "", head, ""]
    if rest:
        out += ["```text", rest, "```", ""]
    if doc is None:
        out += [
            "## Results",
            "",
            f"No results file: `benchmarks/results/{script}.json` was not produced for this "
            "release. Run it with:",
            "",
            "```bash",
            f"python benchmarks/{script}.py",
            "```",
            "",
            "See `benchmarks/README.md` for its options, its peers and how long it takes.",
            "",
        ]
        return "\n".join(out)
    out += ["## The run", "", f"Command: `{doc['command']}`", ""]
    out += [*env_lines(doc["env"]), ""]
    for table in doc["tables"]:
        out.append(render_table(table))
    return "\n".join(out)


def write_pages(out_dir: Path, bench: Path = BENCH, results: Path = RESULTS) -> list[Path]:
    """Write every script's page into ``out_dir``; return the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for script in sorted(bench.glob("bench_*.py")):
        name = script.stem
        res = results / f"{name}.json"
        doc = json.loads(res.read_text()) if res.exists() else None
        page = out_dir / f"{name}.md"
        text = render_page(name, script_summary(script), doc)
        if not page.exists() or page.read_text() != text:
            page.write_text(text)
        written.append(page)
    return written


def generate(app: Any) -> None:
    write_pages(Path(app.srcdir) / OUT_DIR)


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", generate)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}


if __name__ == "__main__":
    for p in write_pages(Path(sys.argv[1])):
        print(p)
