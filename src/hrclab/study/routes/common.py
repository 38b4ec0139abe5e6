"""What the routers share: the app's :class:`~hrclab.study.live.StudyContext` as a dependency.

:func:`~hrclab.study.app.create_app` keeps the context in ``app.state.ctx``; a route takes it as
a parameter ``ctx: Ctx`` (``Annotated[StudyContext, Depends(get_ctx)]``), for HTTP and
websocket routes alike, so no route closes over the app's state.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends
from starlette.requests import HTTPConnection

from hrclab.study.live import StudyContext

__all__ = ["Ctx", "get_ctx"]


async def get_ctx(conn: HTTPConnection) -> StudyContext:
    """The study context of the app serving ``conn`` (``app.state.ctx``)."""
    return conn.app.state.ctx


Ctx = Annotated[StudyContext, Depends(get_ctx)]
