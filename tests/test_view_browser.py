"""The 3D view in a real browser: the distribution's Chromium, headless, loads the HTML file.

Chromium is Debian's package (``apt-get install chromium``, which ``.ci/run`` does when
it is missing), driven by Python playwright with ``executable_path``; a browser
download of playwright's own (``playwright install``) is not used. WebGL runs on
SwiftShader, the software renderer (without it the 3D canvas stays blank
headless). Every request other than the file itself is refused and recorded: the
page must need no network.

The tests skip, saying why, only where there is no Chromium or no playwright; under
``CI=true`` that is a failure. They check that the page renders without console
errors, that a screenshot shows the robot (pixels of the arm's colour, which vanish
when the robot's traces are hidden), and that dragging the time slider and pressing
Play move the robot (the screenshots differ in the robot's region).
"""

from __future__ import annotations

import colorsys
import io
import os
import re
import shutil
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from conftest import REPO

from mwr_opt.problem import load_problem
from mwr_opt.strategies import plan
from mwr_opt.view3d import DIV_ID, ROBOT_PARTS, view, view_html

CHROMIUM = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
"""Where Debian's (and Ubuntu's) chromium package puts the browser."""

FLAGS = [
    # WebGL on SwiftShader (software rendering): the headless 3D canvas is blank without it
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--use-gl=angle",
    "--ignore-gpu-blocklist",
    # a container as root, and nothing of Chromium's own going to a network
    "--no-sandbox",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
]

FRAMES = 12
VIEWPORT = {"width": 1000, "height": 760}
HUE_TOLERANCE = 0.035  # of a full turn (12.6°): the shading changes lightness, not hue


def _unavailable(reason: str) -> None:
    """Skip, saying why; under CI=true a missing browser is a failure, not a skip."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason}: CI must run the browser test (.ci/run installs chromium)")
    pytest.skip(reason)


def _chromium() -> str:
    found = [path for path in CHROMIUM if os.access(path, os.X_OK)]
    which = shutil.which("chromium")
    if not found and which is None:
        _unavailable(
            "no Chromium from the distribution's packages (apt-get install -y chromium; "
            "playwright's own browser download does not work here)"
        )
    return found[0] if found else str(which)


@dataclass
class Page:
    """A loaded view: the playwright page, what it logged and what it tried to fetch."""

    page: Any
    frames: int
    arm_colour: tuple[int, int, int]
    errors: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)

    def evaluate(self, script: str) -> Any:
        return self.page.evaluate(script)

    def settle(self) -> None:
        """Wait until the scene has drawn what was asked (two animation frames, then a pause)."""
        self.page.evaluate(
            "() => new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)))"
        )
        self.page.wait_for_timeout(300)

    def screenshot(self) -> np.ndarray:
        """(H, W, 3) RGB pixels of the figure, the legend painted white (its swatches have
        the robot's colours but are not the robot)."""
        from PIL import Image

        self.settle()
        figure = self.page.locator(f"#{DIV_ID}")
        png = figure.screenshot()
        pixels = np.array(Image.open(io.BytesIO(png)).convert("RGB"))
        outer, legend = figure.bounding_box(), figure.locator(".legend").bounding_box()
        if outer is not None and legend is not None:
            top, left = round(legend["y"] - outer["y"]), round(legend["x"] - outer["x"])
            bottom, right = top + round(legend["height"]) + 1, left + round(legend["width"]) + 1
            pixels[max(top, 0) : bottom, max(left, 0) : right] = 255
        return pixels

    def active_step(self) -> int:
        return int(
            self.evaluate(f"document.getElementById('{DIV_ID}')._fullLayout.sliders[0].active")
        )

    def rail(self) -> dict[str, float]:
        box = self.page.locator(f"#{DIV_ID} .slider-rail-rect").bounding_box()
        assert box is not None, "the time slider is not drawn"
        return box

    def drag_slider_to(self, fraction: float) -> None:
        """Drag the slider's grip with the mouse to ``fraction`` of the rail."""
        grip = self.page.locator(f"#{DIV_ID} .slider-grip-rect").bounding_box()
        rail = self.rail()
        assert grip is not None
        mouse = self.page.mouse
        mouse.move(grip["x"] + grip["width"] / 2, grip["y"] + grip["height"] / 2)
        mouse.down()
        mouse.move(rail["x"] + fraction * rail["width"], rail["y"] + rail["height"] / 2, steps=8)
        mouse.up()


def robot_mask(pixels: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    """(H, W) pixels of the robot's arm colour: its hue, saturated, whatever the shading."""
    hue, saturation, _ = colorsys.rgb_to_hsv(*(c / 255 for c in colour))
    rgb = pixels.astype(float) / 255
    high, low = rgb.max(axis=2), rgb.min(axis=2)
    chroma = high - low
    with np.errstate(divide="ignore", invalid="ignore"):
        red, green, blue = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        h = (
            np.where(
                high == red,
                ((green - blue) / chroma) % 6,
                np.where(high == green, (blue - red) / chroma + 2, (red - green) / chroma + 4),
            )
            / 6
        )
        s = np.where(high > 0, chroma / high, 0)
    distance = np.abs((h - hue + 0.5) % 1.0 - 0.5)
    return (chroma > 0.15) & (s > 0.6 * saturation) & (distance < HUE_TOLERANCE) & (high > 0.3)


def region(*masks: np.ndarray) -> tuple[slice, slice]:
    """The bounding box of the pixels of any of ``masks``, 10 pixels wider on each side."""
    rows, columns = np.nonzero(np.logical_or.reduce(masks))
    return (
        slice(max(rows.min() - 10, 0), rows.max() + 11),
        slice(max(columns.min() - 10, 0), columns.max() + 11),
    )


@pytest.fixture(scope="module")
def loaded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Page]:
    executable = _chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("the playwright package is not installed (pip install -e '.[dev]')")
    problem = load_problem(REPO / "problems" / "paper_line.toml")
    solution = plan(problem, "optimal", objective="min_time")
    figure = view(solution, problem, frames=FRAMES)
    arm = next(trace for trace in figure.data if trace.name == "arm")
    colour = tuple(int(v) for v in re.findall(r"\d+", arm.color))
    folder = tmp_path_factory.mktemp("browser")
    html = folder / "view.html"
    html.write_text(view_html(figure), encoding="utf-8")
    with sync_playwright() as driver:
        context = driver.chromium.launch_persistent_context(
            str(folder / "profile"),  # a fresh profile, nothing from an earlier run
            executable_path=executable,
            headless=True,
            args=FLAGS,
            viewport=VIEWPORT,
        )
        try:
            page = context.pages[0] if context.pages else context.new_page()
            loaded = Page(page, len(figure.frames), colour)  # type: ignore[arg-type]

            def route(request_route: Any) -> None:
                url = request_route.request.url
                if url.startswith(("file:", "data:", "blob:")):
                    request_route.continue_()
                else:
                    loaded.refused.append(url)
                    request_route.abort()

            context.route("**/*", route)
            page.on(
                "console", lambda m: loaded.errors.append(m.text) if m.type == "error" else None
            )
            page.on("pageerror", lambda error: loaded.errors.append(str(error)))
            page.goto(html.as_uri())
            page.wait_for_function(
                f"() => {{ const gd = document.getElementById('{DIV_ID}');"
                " return gd && gd._fullLayout && gd.querySelector('canvas') !== null; }"
            )
            yield loaded
        finally:
            context.close()


@pytest.fixture
def at_start(loaded: Page) -> Page:
    """The view at its first frame."""
    loaded.drag_slider_to(0.0)
    loaded.settle()
    assert loaded.active_step() == 0
    return loaded


def test_the_page_renders_without_errors_or_network(loaded: Page):
    pixels = loaded.screenshot()
    assert loaded.errors == []
    assert loaded.refused == []
    webgl = loaded.evaluate(
        "() => { const c = document.createElement('canvas');"
        " return !!(c.getContext('webgl') || c.getContext('experimental-webgl')); }"
    )
    assert webgl, "no WebGL: the SwiftShader flags did not take"
    assert pixels.std() > 10  # not a blank page


def test_the_screenshot_shows_the_robot_where_its_traces_draw(at_start: Page):
    page = at_start
    shown = robot_mask(page.screenshot(), page.arm_colour)
    assert shown.sum() > 500, "no pixels of the arm's colour"
    robot = list(range(len(ROBOT_PARTS)))
    page.evaluate(f"Plotly.restyle('{DIV_ID}', {{visible: false}}, {robot})")
    try:
        hidden = robot_mask(page.screenshot(), page.arm_colour)
    finally:
        page.evaluate(f"Plotly.restyle('{DIV_ID}', {{visible: true}}, {robot})")
    assert hidden.sum() < 0.02 * shown.sum()  # those pixels were the robot
    assert page.errors == []


def test_dragging_the_slider_moves_the_robot(at_start: Page):
    page = at_start
    before = page.screenshot()
    page.drag_slider_to(1.0)
    assert page.active_step() == page.frames - 1
    after = page.screenshot()
    first, last = robot_mask(before, page.arm_colour), robot_mask(after, page.arm_colour)
    assert first.sum() > 500 and last.sum() > 500
    box = region(first, last)
    moved = np.logical_xor(first[box], last[box]).sum() / max(first.sum(), last.sum())
    assert moved > 0.1, "the robot's pixels did not move"
    changed = np.abs(before[box].astype(int) - after[box].astype(int)).max(axis=2) > 30
    assert changed.mean() > 0.01  # the screenshots differ in the robot's region
    assert page.errors == []


def test_play_moves_the_robot_to_the_end(at_start: Page):
    page = at_start
    start = robot_mask(page.screenshot(), page.arm_colour)
    page.page.locator(f"#{DIV_ID} .updatemenu-button", has_text="Play").click()
    page.page.wait_for_function(
        f"() => document.getElementById('{DIV_ID}')._fullLayout.sliders[0].active"
        f" === {page.frames - 1}",
        timeout=30_000,
    )
    end = robot_mask(page.screenshot(), page.arm_colour)
    page.drag_slider_to(1.0)
    dragged = robot_mask(page.screenshot(), page.arm_colour)
    box = region(start, end)
    assert np.logical_xor(start[box], end[box]).sum() > 0.1 * start.sum()
    same = np.logical_and(end, dragged).sum() / np.logical_or(end, dragged).sum()
    assert same > 0.9  # Play ends where the slider's last step is
    assert page.errors == []


@pytest.mark.parametrize("ci", ["true", ""])
def test_no_browser_skips_with_the_reason_only_outside_ci(monkeypatch, ci):
    monkeypatch.setattr(sys.modules[__name__], "CHROMIUM", ("/nonexistent/chromium",))
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setenv("CI", ci)
    outcome = pytest.fail.Exception if ci == "true" else pytest.skip.Exception
    with pytest.raises(outcome, match="apt-get install -y chromium"):
        _chromium()
