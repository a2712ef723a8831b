"""Where pace-twin writes files a user made (tuned parameters, a measured duration model): never into
the installed package, but into the user data directory (``platformdirs``; on Linux
``$XDG_DATA_HOME/pace-twin``, by default ``~/.local/share/pace-twin``) unless ``--out`` says otherwise.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["user_data_dir"]

APP_NAME = "pace-twin"


def user_data_dir() -> Path:
    """The user data directory of pace-twin (not created here; writers create it)."""
    import platformdirs

    return Path(platformdirs.user_data_path(APP_NAME, appauthor=False))
