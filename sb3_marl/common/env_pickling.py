"""Pickling envs as they are, mid-episode, for training checkpoints (gymnasium's ``EzPickle`` would rebuild them)."""

import copyreg
import io
from typing import Any

import cloudpickle
from gymnasium.utils import EzPickle


def _set_dict(obj: Any, state: dict[str, Any]) -> None:
    obj.__dict__.update(state)


def _new_surface(size: tuple[int, int]) -> Any:
    import pygame

    return pygame.Surface(size)


def _new_font(path: str, size: float) -> Any:
    import pygame.freetype

    pygame.freetype.init()
    return pygame.freetype.Font(path, size)


class _AsIsPickler(cloudpickle.Pickler):
    """
    Pickles objects with their attributes as they are. gymnasium's ``EzPickle`` (mpe2's envs and PettingZoo's
    wrappers use it) pickles only the constructor's arguments, so an unpickled env would be a new one, reset.
    """

    def reducer_override(self, obj: Any) -> Any:
        # mpe2's envs keep a drawing surface and a font even without rendering: rebuilt from their sizes and file
        if type(obj).__module__.startswith("pygame") and type(obj).__name__ == "Surface":
            return _new_surface, (obj.get_size(),)
        if type(obj).__module__.startswith("pygame") and type(obj).__name__ == "Font":
            return _new_font, (obj.path, obj.size)
        if isinstance(obj, EzPickle) and not isinstance(obj, type):
            return copyreg.__newobj__, (type(obj),), obj.__dict__, None, None, _set_dict  # type: ignore[attr-defined]
        return super().reducer_override(obj)


def _dumps_as_is(obj: Any) -> bytes:
    file = io.BytesIO()
    _AsIsPickler(file).dump(obj)
    return file.getvalue()
