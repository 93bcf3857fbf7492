"""The TOML configuration: its schema, its sections, and loading one.

The configuration layer reads TOML and builds the method's parameter objects
(:mod:`hiac_design.params`) and its own settings from it; it imports no engine package
(``stage1``, ``stage2``, ``robots``), and no engine imports it: :func:`hiac_design.design.
resolve` is the one translator from a :class:`Config` to what the engines take.

- :mod:`.schema`: what a section is, how an error is blamed on a dotted key, how a section
  is written back;
- :mod:`.sections`: ``[switching]``, ``[implementation]``, ``[cost]``, ``[duty_map]``,
  ``[log]``; :mod:`.signoff`: ``[signoff]``; :mod:`.robot`: ``[robot]``;
- :mod:`.loader`: :class:`Config`, the embedded default, :func:`load_config`;
- :mod:`.edit`: a change as TOML lines, and made in a file's own text (comments kept).
"""

from .edit import apply_change, toml_lines
from .loader import (
    Config,
    config_from_dict,
    config_key,
    default_config,
    load_config,
    parse_config,
)
from .robot import RobotSettings
from .sections import Cost, DutyMapSettings, Implementation, LogSettings, Switching
from .signoff import BOX_SOURCES, Signoff
from .sources import key_sources, section_sources

__all__ = ["BOX_SOURCES", "LogSettings", "apply_change", "config_key", "key_sources",
           "section_sources", "toml_lines"]
