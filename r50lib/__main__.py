"""``python -m r50lib``: see :mod:`r50lib.cli`."""

from .cli import main

__all__: list[str] = []

raise SystemExit(main())
