"""asyncio.TaskGroup and exception groups on Python 3.10 (JetPack 6) as on 3.11+."""

from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import builtins
    from asyncio import TaskGroup

    BaseExceptionGroup = builtins.BaseExceptionGroup
else:
    from exceptiongroup import BaseExceptionGroup
    from taskgroup import TaskGroup

__all__ = ["BaseExceptionGroup", "TaskGroup"]
