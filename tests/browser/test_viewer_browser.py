"""The episode viewer in a real browser: headless Chromium from Debian's ``chromium`` package, driven by Playwright's
Python API through its ``executable_path`` (no browser is downloaded). Run by `make test-viewer` only (see
conftest.py beside this file).

The page of a swarm episode opens from disk with the network off and logs no error; setting the slider to step t
draws every body at the trajectory's position of step t (read back from the page's ``window.viewer``); play advances
time and pause stops it; a screenshot has each body's colour where the page says it drew it. Set
``PACKHUNT_VIEWER_SCREENSHOT=path.png`` to keep the screenshot (docs/img/viewer.png is one).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image
from playwright.sync_api import sync_playwright

import packhunt
from packhunt.core.evaluate import simulate
from packhunt.core.scripted import get_policy
from packhunt.viz.html import read_episode_data, write_episode_html

CHROMIUM = os.environ.get("PACKHUNT_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
HALF_CM = 0.005 + 1e-4  # positions are stored in integers of 0.01 m
HANDOVER_STEP = 115  # the attack passes from group 2 to group 1 (0-based) in this episode
VIEWPORT = {"width": 1400, "height": 1000}


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """The page of a swarm of 12 under the heuristic at a_max 0.75, seed 0 (exposed after 340 steps, 2 handovers)."""
    env, params = packhunt.make("swarm", enemy_max_accel=0.75)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    traj = simulate(env, params, get_policy("heuristic", env), jax.random.PRNGKey(1), state)
    path = tmp_path_factory.mktemp("viewer") / "episode.html"
    write_episode_html(traj, env, params, path, base=state.base, title="swarm of 12, heuristic, a_max^enemy 0.75 m/s²")
    return path, traj, read_episode_data(path.read_text())


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"no Chromium at {CHROMIUM}: install Debian's package (apt-get install chromium)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        yield browser
        browser.close()


@pytest.fixture()
def page(browser, episode):
    """The episode's page, offline; ``page.problems`` collects console errors, page errors and any request that
    leaves the file."""
    context = browser.new_context(viewport=VIEWPORT, device_scale_factor=1, offline=True)
    page = context.new_page()
    page.problems = []
    page.on("console", lambda m: m.type == "error" and page.problems.append(f"console: {m.text}"))
    page.on("pageerror", lambda e: page.problems.append(f"page error: {e}"))
    url = episode[0].resolve().as_uri()
    page.on("request", lambda r: r.url != url and page.problems.append(f"request: {r.url}"))
    page.goto(url)
    page.wait_for_function("window.viewer !== undefined")
    yield page
    context.close()


def _set_slider(page, t: int) -> None:
    page.eval_on_selector("#slider", "(el, t) => { el.value = String(t); el.dispatchEvent(new Event('input')); }", t)


def test_the_page_loads_offline_with_no_console_error(page, episode):
    _, traj, _ = episode
    assert page.evaluate("window.viewer.steps") == traj.steps
    assert page.title().startswith("swarm of 12")
    assert page.inner_text("#clock").endswith(f"step 0 / {traj.steps}")
    assert page.problems == []


@pytest.mark.parametrize("t", [0, 57, HANDOVER_STEP, 340])
def test_the_slider_draws_the_bodies_at_step_t(page, episode, t):
    _, traj, data = episode
    _set_slider(page, t)
    drawn = page.evaluate("window.viewer.drawnPositions()")
    assert drawn["step"] == t == page.evaluate("window.viewer.step()")
    uav = np.array([[b["x"], b["y"]] for b in drawn["uavs"]])
    np.testing.assert_allclose(uav, traj.uav_pos[t], atol=HALF_CM, rtol=0)
    np.testing.assert_allclose([drawn["enemy"]["x"], drawn["enemy"]["y"]], traj.enemy_pos[t], atol=HALF_CM, rtol=0)
    # on screen: x to the right and y up, at one scale, from the base's point
    s, base = drawn["scale_px_per_m"], drawn["base"]
    pixels = np.array([[b["px"], b["py"]] for b in drawn["uavs"] + [drawn["enemy"]]])
    metres = np.vstack([uav, [[drawn["enemy"]["x"], drawn["enemy"]["y"]]]])
    expected = np.array([base["px"], base["py"]]) + (metres - np.array(data["base"])) * np.array([s, -s])
    np.testing.assert_allclose(pixels, expected, atol=1e-6)
    assert page.inner_text("#inrange") == f"{data['in_range_count'][t]} / 4"
    assert page.inner_text("#attack") == str(data["attack_group"][t])  # 0-based, as the env's infos
    actions = page.eval_on_selector_all("#uavs tbody tr", "rows => rows.map(r => r.cells[2].textContent)")
    if t == traj.steps:  # no action after the last step
        assert actions == ["\u2014"] * 12
    else:
        assert actions == ["PD (backup)" if row[t] == -1 else data["action_names"][row[t]] for row in data["actions"]]
    if t == HANDOVER_STEP:
        assert "group 2 \u2192 group 1" in page.inner_text("#note")
    if t == traj.steps:
        assert page.inner_text("#outcome") == "exposed"
    assert page.problems == []


def test_groups_and_uavs_are_numbered_from_0(page, episode):
    """The legend, the table and the UAV menu number groups and UAVs as the env's infos and PettingZoo's agents
    ``uav_0 ...`` do, and the legend says the paper counts from 1."""
    _, traj, data = episode
    legend = page.inner_text("#legend")
    for g in range(data["n_groups"]):
        assert f"group {g} (UAVs {4 * g}\u2013{4 * g + 3})" in legend
    assert "numbered from 0" in legend and "count from 1" in legend
    uavs = page.eval_on_selector_all("#uavs tbody tr", "rows => rows.map(r => r.cells[0].textContent)")
    assert uavs == [str(i) for i in range(12)]
    groups = page.eval_on_selector_all("#uavs tbody tr", "rows => rows.map(r => r.cells[1].textContent.split(' ')[0])")
    assert groups == [str(i // 4) for i in range(12)]
    options = page.eval_on_selector_all("#uav option", "os => os.map(o => o.textContent)")
    assert options == [f"UAV {i} (group {i // 4})" for i in range(12)]
    assert page.problems == []


def test_play_advances_time_and_pause_stops_it(page):
    _set_slider(page, 0)
    page.select_option("#speed", "20")
    page.click("#play")
    page.wait_for_function("window.viewer.step() > 5", timeout=5000)
    assert page.evaluate("window.viewer.playing()")
    page.click("#play")  # pause
    stopped = page.evaluate("window.viewer.step()")
    page.wait_for_timeout(400)
    assert page.evaluate("window.viewer.step()") == stopped and not page.evaluate("window.viewer.playing()")
    assert int(page.input_value("#slider")) == stopped
    page.click("#fwd")
    assert page.evaluate("window.viewer.step()") == stopped + 1
    page.click("#back")
    page.click("#back")
    assert page.evaluate("window.viewer.step()") == stopped - 1
    assert page.evaluate("window.viewer.drawnPositions().step") == stopped - 1
    assert page.problems == []


def _visible(bodies: list[dict], margin: float = 3.0) -> list[dict]:
    """The bodies no other body's marker covers (the enemy is drawn last, over the UAVs)."""
    out = []
    for i, b in enumerate(bodies):
        others = bodies[:i] + bodies[i + 1:]
        if all(max(abs(b["px"] - o["px"]), abs(b["py"] - o["py"])) > b["half"] + o["half"] + margin for o in others):
            out.append(b)
    return out


def test_a_screenshot_has_the_bodies_colours_at_their_drawn_positions(page, episode, tmp_path):
    _set_slider(page, HANDOVER_STEP + 3)
    drawn = page.evaluate("window.viewer.drawnPositions()")
    path = Path(os.environ.get("PACKHUNT_VIEWER_SCREENSHOT") or tmp_path / "viewer.png")
    path.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(path), full_page=True)
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    bodies = _visible(drawn["uavs"] + [drawn["enemy"]])
    assert len(bodies) >= 10, "the bodies of this step overlap: pick another"
    for b in bodies:
        x, y = int(round(b["px"])), int(round(b["py"]))
        patch = img[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3)
        want = np.round(np.array(to_rgb(b["color"])) * 255)
        assert np.abs(patch - want).max() <= 8, f"{b.get('i', 'enemy')} at ({x}, {y}): {patch[4]} vs {want}"
    assert page.problems == []
