"""Render every scenario in its reset state (seed 0) into one picture with a legend: ``docs/scenarios.png``.

Run from the repository root: ``python docs/make_scenarios_figure.py [--out docs/scenarios.png]``.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
import pygame

from sb3_marl.envs import make_env
from sb3_marl.envs.registry import SCENARIOS
from sb3_marl.envs.scenarios._world import (
    AGENT_COLOR,
    OBSTACLE_COLOR,
    PREDATOR_COLOR,
    PREY_COLOR,
    TARGET_COLOR,
    WALL_COLOR,
)

PANEL = 300
TITLE = 30
COLUMNS = 4


def rgb(color: np.ndarray) -> tuple[int, int, int]:
    """An RGB colour in [0, 1] as 0-255 integers."""
    return int(color[0] * 255), int(color[1] * 255), int(color[2] * 255)


def draw_legend(surface: pygame.Surface, font: pygame.font.Font, left: int, top: int) -> None:
    """Draw the colour key of the entities into the panel whose corner is ``(left, top)``."""
    rows = [
        ("agent (learning)", "disc", AGENT_COLOR),
        ("predator (learning)", "disc", PREDATOR_COLOR),
        ("prey (scripted)", "small", PREY_COLOR),
        ("target (number = its agent", "ring", TARGET_COLOR),
        ("   in simple tunnel)", None, None),
        ("obstacle", "big", OBSTACLE_COLOR),
        ("wall", "rect", WALL_COLOR),
    ]
    y = top + TITLE + 20
    for text, shape, color in rows:
        centre = (left + 30, y + 8)
        if shape == "disc":
            pygame.draw.circle(surface, rgb(color), centre, 10)
            pygame.draw.circle(surface, (0, 0, 0), centre, 10, 2)
        elif shape == "small":
            pygame.draw.circle(surface, rgb(color), centre, 6)
            pygame.draw.circle(surface, (0, 0, 0), centre, 6, 2)
        elif shape == "ring":
            pygame.draw.circle(surface, rgb(color), centre, 9, 4)
        elif shape == "big":
            pygame.draw.circle(surface, rgb(color), centre, 12)
        elif shape == "rect":
            pygame.draw.rect(surface, rgb(color), pygame.Rect(left + 16, y, 28, 16))
        surface.blit(font.render(text, True, (0, 0, 0)), (left + 55, y))
        y += 34


def main(out: str) -> None:
    """Render the scenarios and write the picture to ``out``."""
    pygame.font.init()
    font = pygame.font.Font(None, 23)
    names = list(SCENARIOS)
    rows = (len(names) + 1 + COLUMNS - 1) // COLUMNS  # one more cell for the legend
    figure = pygame.Surface((COLUMNS * PANEL, rows * (PANEL + TITLE)))
    figure.fill((255, 255, 255))
    for index, name in enumerate(names):
        env = make_env(name, render_mode="rgb_array")
        env.reset(seed=0)
        image = env.render()
        env.close()
        panel = pygame.transform.smoothscale(pygame.surfarray.make_surface(np.transpose(image, (1, 0, 2))), (PANEL, PANEL))
        left, top = (index % COLUMNS) * PANEL, (index // COLUMNS) * (PANEL + TITLE)
        figure.blit(panel, (left, top + TITLE))
        pygame.draw.rect(figure, (160, 160, 160), pygame.Rect(left, top + TITLE, PANEL, PANEL), 1)
        title = font.render(f"{name}: {env.reward_type} reward", True, (0, 0, 0))
        figure.blit(title, title.get_rect(center=(left + PANEL // 2, top + TITLE // 2)))
    cell = len(names)
    draw_legend(figure, font, (cell % COLUMNS) * PANEL, (cell // COLUMNS) * (PANEL + TITLE))
    pygame.image.save(figure, out)
    print(f"wrote {out} ({os.path.getsize(out) // 1024} KiB)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios.png"))
    main(parser.parse_args().out)
