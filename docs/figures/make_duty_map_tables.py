"""Rewrite the generated tables of docs/duty-map.md from hiac_design.stage2.studies.

    python docs/figures/make_duty_map_tables.py
"""

from __future__ import annotations

import re
from pathlib import Path

from hiac_design import default_config, resolve
from hiac_design.stage2 import studies

PAGE = Path(__file__).resolve().parents[1] / "duty-map.md"
TABLES = {"conventions": studies.convention_table, "parameters": studies.parameter_table,
          "targets": studies.target_table}


def generated_tables() -> dict[str, str]:
    """Each generated table of the page, as markdown."""
    d = resolve(default_config())
    return {name: studies.markdown(f(d.environment, d.adaptation, d.axes[0],
                                     horizon=d.horizon))
            for name, f in TABLES.items()}


def main() -> None:
    text = PAGE.read_text()
    for name, table in generated_tables().items():
        text = re.sub(rf"(<!-- generated: {name} -->\n).*?(<!-- end: {name} -->)",
                      lambda m, t=table: m.group(1) + t + "\n" + m.group(2), text, flags=re.S)
    PAGE.write_text(text)


if __name__ == "__main__":
    main()
