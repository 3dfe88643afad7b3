"""Task definitions, one module per scenario, registered in :data:`PROBLEMS`."""

from __future__ import annotations

#: scenario name -> module that defines it.
PROBLEMS: dict[str, str] = {
    "hunting": "problems.hunting",
}
