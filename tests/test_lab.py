"""``run-bench lab``: the edited scene, the physical side's schedule, and the real server in a real browser.

The server runs as a user runs it (``python -m bench.cli lab SCENE --no-browser``, 64x64 to stay fast)
and is driven by headless Chromium as a person would drive it: a slider and a number input change
``lights[0].quadratic_attenuation``, GL's image and the figures follow, the path tracer's samples grow,
a negative value is refused on the page naming the key while the server goes on serving.  Requests
without the token are refused; Ctrl-C (SIGINT) stops it with exit status 130.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import tomllib
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from chromium import chromium

from bench.scene import SceneError, scene_from_dict
from bench.tools.lab.accumulate import FIRST_SPP, batch_sizes
from bench.tools.lab.edits import EditedScene, EditError, controls

ROOT = Path(__file__).parent.parent
SCENES = ROOT / "scenes"
KEY = "lights[0].quadratic_attenuation"


# --------------------------------------------------------------------------------------------
# The edited scene and the schedule
# --------------------------------------------------------------------------------------------


def test_a_change_is_checked_as_a_scene_files_value_and_a_refusal_keeps_the_last_good_scene():
    edits = EditedScene(SCENES / "teapot-gold.toml", (32, 32))
    gold = edits.scene.shapes[0].material
    edits.change("shapes[0].material.diffuse[1]", 0.3)  # a channel of a material the file names ("gold")
    assert edits.scene.shapes[0].material.diffuse == (gold.diffuse[0], 0.3, gold.diffuse[2], gold.diffuse[3])
    assert edits.scene.shapes[0].material.shininess == gold.shininess
    edits.change("light_model.shading", "vertex")
    good = edits.scene
    refusals = [
        ("lights[0].quadratic_attenuation", -1.0, "lights[0].quadratic_attenuation: must be >= 0, got -1"),
        ("lights[0].quadratic_attenuation", "x", "lights[0].quadratic_attenuation: expected a number, got 'x'"),
        ("light_model.shading", "flat", "light_model.shading: must be 'fragment' or 'vertex', got 'flat'"),
        ("lights[7].diffuse", [1, 1, 1], "lights[7].diffuse: lights[7] does not exist"),
        ("shapes[0].filename", "/etc/passwd", "shapes[0].filename: not a value the lab changes"),
        ("lights[0].diffuse", {"a": 1}, "lights[0].diffuse: expected a number"),
        ("camera.fov", float("nan"), "camera.fov: expected a finite number"),
    ]
    for key, value, message in refusals:
        with pytest.raises(SceneError) as err:
            edits.change(key, value)
        assert "teapot-gold.toml: " in str(err.value) and message in str(err.value), str(err.value)
        assert edits.scene is good
    with pytest.raises(EditError, match="expected a dotted key"):
        edits.change("lights[0", 1)
    # The file's own resolution is what is saved; the lab renders at the override.
    assert edits.scene.camera.resolution == (32, 32) and edits.file_scene().camera.resolution == (256, 256)


def test_a_scalar_scale_is_changed_by_component_and_the_controls_name_scene_keys():
    edits = EditedScene(SCENES / "spot-square.toml")
    edits.change("shapes[0].scale[0]", 3.0)  # the file gives scale = 2.5
    assert edits.scene.shapes[0].scale == (3.0, 2.5, 2.5)
    keys = {c.key: c for c in controls(edits.scene)}
    assert keys[KEY].kind == "number" and keys[KEY].value == 0.25
    assert {"lights[0].diffuse[0]", "lights[0].diffuse[2]", "shapes[0].material.shininess"} <= set(keys)
    assert "lights[0].diffuse[3]" not in keys  # colours by channel, RGB
    assert keys["light_model.shading"].choices == ("fragment", "vertex")
    assert keys["light_model.two_side"].kind == "switch"
    assert "shapes[0].radius" not in keys  # a rectangle has no radius
    for key, c in keys.items():  # every control's key is one the loader takes back with its own value
        if c.kind == "number":
            EditedScene(SCENES / "spot-square.toml").change(key, c.value)


def test_the_batches_start_small_double_and_stop_at_the_most_samples():
    assert FIRST_SPP == 2
    assert list(batch_sizes(64 * 64, 1024)) == [2, 2, 4, 8, 16, 32, 64, 128, 256, 256, 256]
    assert list(batch_sizes(256 * 256, 64)) == [2, 2, 4, 8, 16, 16, 16]  # 16 spp: 2^20 samples a batch at 256^2
    assert list(batch_sizes(2048 * 2048, 6)) == [2, 2, 2]  # never fewer than two samples a batch


# --------------------------------------------------------------------------------------------
# The server
# --------------------------------------------------------------------------------------------


def start_lab(out: Path, *extra: str) -> tuple[subprocess.Popen, str]:
    """``run-bench lab spot-square --no-browser --resolution 64x64``; the process and the address it printed."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "bench.cli", "lab", str(SCENES / "spot-square.toml"), "--no-browser",
               "--resolution", "64x64", "--out", str(out), *extra]  # fmt: skip
    process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first: list[str] = []
    reader = threading.Thread(target=lambda: first.append(process.stdout.readline()), daemon=True)
    reader.start()
    reader.join(60)
    if not first or not first[0].startswith("http://"):
        process.kill()
        pytest.fail(f"run-bench lab printed no address: {first} {process.stderr.read()[-2000:]}")
    return process, first[0].strip()


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    process, url = start_lab(tmp_path_factory.mktemp("lab-reports"))
    yield url
    process.send_signal(signal.SIGINT)
    try:
        process.wait(20)
    except subprocess.TimeoutExpired:
        process.kill()


def get(url: str, data: bytes | None = None, headers: dict | None = None) -> tuple[int, bytes]:
    request = urllib.request.Request(url, data=data, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=30) as reply:
            return reply.status, reply.read()
    except urllib.error.HTTPError as err:
        return err.code, err.read()


def address(url: str) -> tuple[str, str]:
    """(http://127.0.0.1:PORT, token) of the printed address."""
    base, token = url.split("/?token=")
    return base, token


def test_the_address_is_local_and_every_request_needs_the_token(lab):
    base, token = address(lab)
    assert base.startswith("http://127.0.0.1:")
    for path in ("/", "/events", "/scene.toml", "/change", "/report"):
        assert get(base + path)[0] == 403, path
        assert get(base + path + "?token=wrong" + token[:4])[0] == 403, path
    assert get(base + "/change", b'{"key": "lights[0].quadratic_attenuation", "value": 1}')[0] == 403
    assert get(lab)[0] == 200
    assert get(lab, headers={"Host": "example.com"})[0] == 400  # a page of another site cannot reach it by name
    port = int(base.rsplit(":", 1)[1])
    others = {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), port, socket.AF_INET)} - {"127.0.0.1"}
    for host in others - {h for h in others if h.startswith("127.")}:  # any other address of this machine
        with pytest.raises(OSError), socket.create_connection((host, port), timeout=2):
            pass


def test_changes_are_validated_like_scene_files(lab):
    base, token = address(lab)
    url = f"{base}/change?token={token}"
    for body, message in (
        (b"not json", "expected JSON"),
        (b'{"key": "lights[0].quadratic_attenuation"}', "exactly a key and a value"),
        (b'{"key": "lights[0].quadratic_attenuation", "value": -1}', "lights[0].quadratic_attenuation: must be >= 0"),
        (b'{"key": "shapes[0].filename", "value": "/etc/passwd"}', "shapes[0].filename: not a value the lab"),
        (b'{"key": "camera", "value": {"eye": [0, 0, 1]}}', "camera: expected a number"),
        (b"[" * 100000, "at most"),
    ):
        status, reply = get(url, body)
        assert status in (400, 413) and message in json.loads(reply)["error"], (body[:40], reply)
    status, text = get(f"{base}/scene.toml?token={token}")
    assert status == 200
    saved = scene_from_dict(tomllib.loads(text.decode()), "saved.toml")  # the last good scene, loadable
    assert saved.lights[0].quadratic_attenuation >= 0


def wait_for(driver, script: str, seconds: float = 30, *args):
    deadline = time.monotonic() + seconds
    while True:
        value = driver.execute_script(script, *args)
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out waiting for: {script}"
        time.sleep(0.05)


def canvas_sum(driver, canvas_id: str) -> int:
    return driver.execute_script(
        "const c = document.getElementById(arguments[0]);"
        "return c.getContext('2d').getImageData(0, 0, c.width, c.height).data.reduce((a, b) => a + b, 0)",
        canvas_id,
    )


def test_the_page_follows_a_change_and_refuses_a_bad_value(lab, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    with chromium() as browser:
        browser.get(lab)
        wait_for(browser, "return document.body.dataset.ready === '1'")
        assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []
        gl, phys = browser.find_element(By.ID, "gl-image"), browser.find_element(By.ID, "physical-image")
        assert gl.tag_name == phys.tag_name == "canvas"
        wait_for(browser, "return Number(document.getElementById('physical-spp').textContent) > 0")
        wait_for(browser, "return document.getElementById('total-bias').textContent.includes('%')")
        wait_for(browser, "return document.querySelector('#budget-bar svg g.budget-physics')")
        assert browser.find_elements(By.CSS_SELECTOR, "#rung-rows .rung")

        # A change: GL's image is redrawn (darker: more attenuation), the figures follow.
        before_gl, before_bias = canvas_sum(browser, "gl-image"), browser.find_element(By.ID, "total-bias").text
        field = browser.find_element(By.CSS_SELECTOR, f'input.value[data-key="{KEY}"]')
        field.clear()
        field.send_keys("2.0\n")
        wait_for(browser, "return document.getElementById('gl-image').dataset.generation === '1'")
        assert canvas_sum(browser, "gl-image") < before_gl
        wait_for(browser, "return document.getElementById('physical-image').dataset.generation === '1'")
        wait_for(browser, "return document.getElementById('figures').dataset.generation === '1'")
        assert browser.find_element(By.ID, "total-bias").text != before_bias
        slider = browser.find_element(By.CSS_SELECTOR, f'input.range[data-key="{KEY}"]')
        assert float(slider.get_property("value")) == 2.0  # the slider follows the number, its range widened
        slider.send_keys(Keys.ARROW_LEFT)  # one step of 0.01
        wait_for(browser, "return document.getElementById('gl-image').dataset.generation === '2'")
        assert float(field.get_property("value")) == pytest.approx(1.99)  # the number follows the slider

        # The physical samples grow while nothing changes.
        first = int(wait_for(browser, "return Number(document.getElementById('physical-spp').textContent)"))
        wait_for(browser, "return Number(document.getElementById('physical-spp').textContent) > arguments[0]", 60,
                 first)  # fmt: skip

        # A negative value: the loader's line naming the key, the last good scene kept, the server serving.
        field.clear()
        field.send_keys("-1\n")
        error = wait_for(browser, "return document.getElementById('error').textContent")
        assert f"{KEY}: must be >= 0, got -1" in error and "spot-square.toml" in error
        assert browser.find_element(By.ID, "gl-image").get_attribute("data-generation") == "2"
        field.clear()
        field.send_keys("0.5\n")
        wait_for(browser, "return document.getElementById('gl-image').dataset.generation === '3'")
        assert browser.find_element(By.ID, "error").text == ""
        severe = [e["message"] for e in browser.get_log("browser") if e["level"] == "SEVERE"]
        assert len(severe) == 1 and "/change?" in severe[0] and "400 (Bad Request)" in severe[0]  # the refusal
        browser.save_screenshot(str(tmp_path / "lab.png"))


def test_the_report_button_writes_a_normal_runs_report(lab):
    from selenium.webdriver.common.by import By

    with chromium() as browser:
        browser.get(lab)
        wait_for(browser, "return document.body.dataset.ready === '1'")
        browser.find_element(By.ID, "report").click()
        status = wait_for(browser, "const t = document.getElementById('report-status').textContent;"
                                   "return t.startsWith('report written') || t.startsWith('no report') ? t : ''",
                          180)  # fmt: skip
    assert status.startswith("report written: "), status
    index = Path(status.removeprefix("report written: "))
    results = json.loads((index.parent / "results.json").read_text())
    assert [s["stem"] for s in results["scenes"]] == ["spot-square"]
    assert results["scenes"][0]["resolution"] == [64, 64]
    assert 'class="budget-physics"' in index.read_text()


def test_ctrl_c_stops_the_lab(tmp_path):
    process, url = start_lab(tmp_path)
    assert get(url)[0] == 200
    process.send_signal(signal.SIGINT)
    assert process.wait(20) in (0, 130)
    assert "interrupted by SIGINT" in process.stderr.read()
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)
