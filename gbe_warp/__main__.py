"""`python -m gbe_warp` runs the `gbe-warp` command line."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
