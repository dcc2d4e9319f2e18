"""ccgen - symbolic code generation for closed-chain mechanisms (reduced model, controllers, plant)."""
from __future__ import annotations

__version__ = "0.1.0"
