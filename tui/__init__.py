"""bezsurf's terminal app and the renderer it shares with ``bezsurf plot``.

``from tui import BezsurfApp`` imports Textual; ``tui.render`` does not.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from tui.app import BezsurfApp

__all__ = ["BezsurfApp"]


def __getattr__(name: str) -> Any:
    # lazy, so that ``import tui.render`` (bezsurf plot) never pays for importing Textual
    if name == "BezsurfApp":
        from tui.app import BezsurfApp

        return BezsurfApp
    raise AttributeError(f"module 'tui' has no attribute {name!r}")
