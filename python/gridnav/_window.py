"""``render_mode="human"``: the scene in a window, as Minigrid shows its environments, drawn
with pygame (``pip install pygame``) at the environment's ``render_fps``."""

from __future__ import annotations

import importlib.util

import numpy as np

#: Whether pygame is installed (looked up, not imported).
HAS_WINDOW = importlib.util.find_spec("pygame") is not None


class Window:
    """A pygame window showing ``uint8 (height, width, 3)`` pictures, at most ``fps`` a
    second. Opened by the first :meth:`show`; closing it by hand ends nothing but itself."""

    def __init__(self, title: str, fps: int):
        try:
            import pygame
        except ImportError as e:  # pragma: no cover - the message is the point
            raise ImportError('render_mode="human" draws with pygame: pip install pygame') from e
        self._pygame = pygame
        self._title = title
        self._fps = fps
        self._screen = None
        self._clock = None

    def show(self, picture: np.ndarray) -> None:
        """Draws ``picture`` and waits out the rest of the frame's ``1 / fps`` seconds."""
        pygame = self._pygame
        height, width = picture.shape[:2]
        if self._screen is None:
            pygame.init()
            pygame.display.init()
            pygame.display.set_caption(self._title)
            self._screen = pygame.display.set_mode((width, height))
            self._clock = pygame.time.Clock()
        # pygame's surfaces are (width, height, 3).
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(picture.transpose(1, 0, 2)))
        self._screen.blit(surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self._fps)

    @property
    def is_open(self) -> bool:
        """Whether the window has been opened and not closed."""
        return self._screen is not None

    def close(self) -> None:
        """Closes the window (if open)."""
        if self._screen is not None:
            self._pygame.display.quit()
            self._pygame.quit()
            self._screen = None
