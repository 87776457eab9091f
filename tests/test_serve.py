"""``founder-gym serve`` and ``report --html``: a tiny trained reach run served on 127.0.0.1
and driven in headless Chromium (Debian's chromium and chromedriver, which ``make test``
installs), plus the page's input checks without a browser."""

from __future__ import annotations

import io
import json
import shutil
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from PIL import Image

from founder_gym.agents.founder import Founder
from founder_gym.agents.stages import preset as stage_preset
from founder_gym.data.collect import collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.recipes import Part
from founder_gym.eval.evaluate import evaluate, write_evaluation
from founder_gym.serve.inputs import MAX_UPLOAD_BYTES, BadInputError, text_prompt, video_prompt
from founder_gym.serve.jobs import BusyError, JobRunner
from founder_gym.tasks import get_task
from founder_gym.vlm import load_vlm
from founder_gym.vlm.mini import MiniConfig
from founder_gym.vlm.train_mini import MiniTrainConfig, train_mini

ENV = {"image_size": 32, "point_radius": 0.35}
TASK = "reach-top-left"
STEPS = 12  # rollout length on the page
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
WAIT = 120.0


def _npy(video: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, video)
    return buffer.getvalue()


def _gif(video: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    frames = [Image.fromarray(f) for f in video]
    frames[0].save(buffer, format="GIF", save_all=True, append_images=frames[1:], duration=100)
    return buffer.getvalue()


def test_page_inputs_are_checked_where_they_enter():
    video = np.random.default_rng(0).integers(0, 255, (8, 32, 32, 3), dtype=np.uint8)
    assert video_prompt(_npy(video), "clip.npy").shape == (8, 32, 32, 3)
    assert video_prompt(_gif(video), "clip.GIF").shape == (8, 32, 32, 3)
    assert text_prompt("  go left ") == "go left"
    cases = [
        (lambda: text_prompt("   "), "the prompt is empty"),
        (lambda: text_prompt(3), "must be text"),
        (lambda: video_prompt(_npy(video[:5]), "a.npy"), "has 8 frames, this one has 5"),
        (lambda: video_prompt(_npy(video[..., 0]), "a.npy"), r"\(8, H, W, 3\) RGB"),
        (lambda: video_prompt(_npy(video.astype(np.float32)), "a.npy"), "must be uint8"),
        (lambda: video_prompt(b"not an array", "a.npy"), "not a readable .npy"),
        (lambda: video_prompt(b"GIF89a broken", "a.gif"), "not a readable GIF"),
        (lambda: video_prompt(b"hello", "notes.txt"), "not a video prompt file"),
        (lambda: video_prompt(b"", "a.npy"), "is empty"),
        (lambda: video_prompt(b"0" * (MAX_UPLOAD_BYTES + 1), "a.npy"), "at most 8 MiB"),
    ]
    for call, message in cases:
        with pytest.raises(BadInputError, match=message):
            call()
    with pytest.raises(BadInputError) as raised:
        video_prompt(b"0" * (MAX_UPLOAD_BYTES + 1), "a.npy")
    assert raised.value.status == 413


def test_one_job_at_a_time_and_a_failing_job_leaves_the_worker_alive():
    runner = JobRunner()
    gate = threading.Event()
    first = runner.submit("slow", lambda progress: (progress(1, 3), gate.wait(10), {})[2])
    time.sleep(0.05)
    with pytest.raises(BusyError, match=r"job 1 \(slow, step 1/3\) is running"):
        runner.submit("second", lambda progress: {})
    gate.set()
    assert runner.wait(first.id, 10).state == "done"
    failed = runner.wait(runner.submit("bad", lambda p: 1 / 0).id, 10)
    assert failed.state == "error" and "ZeroDivisionError" in failed.error
    assert runner.wait(runner.submit("ok", lambda p: {"x": 1}).id, 10).result == {"x": 1}


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """A tiny reach run with a universal agent and one evaluation, served on a free port."""
    from founder_gym.serve.app import background_server
    from founder_gym.serve.session import ServeSession

    root = tmp_path_factory.mktemp("serve")
    data = root / "reach-v0"
    collect("reach", [Part("random", "reach-center", 1500)], data, image_size=32,
            progress=False, env_kwargs=ENV)  # fmt: skip
    weights = train_mini(
        [OfflineDataset(data)],
        root / "mini.safetensors",
        MiniConfig(dim=32, image_size=32, channels=(8, 16, 32)),
        MiniTrainConfig(steps=60, batch_size=16),
        progress=False,
    )
    vlm = load_vlm("mini", weights=weights)
    steps = {"wm": 60, "mapping": 60, "distance": 60, "aligner": 60, "universal": 20}
    agent = Founder("reach", vlm=vlm, preset="tiny", run_dir=root / "run", progress=False,
                    config=stage_preset("tiny", 32), stage_steps=steps)  # fmt: skip
    agent.pretrain(data).learn_universal()
    saved = agent.save(root / "agents" / "universal")
    result = evaluate(agent, get_task(TASK).env_id, n_episodes=2, max_steps=STEPS, env_kwargs=ENV)
    write_evaluation(saved, result, 0)
    prompts = root / "prompts"  # a prompt set of one video, as founder-gym prompt-set writes
    prompts.mkdir()
    np.save(prompts / "corner.npy", np.full((8, 32, 32, 3), 200, np.uint8))
    video = {"name": "corner", "file": "corner.npy", "shape": [8, 32, 32, 3],
             "source_task": TASK, "camera": None, "target_tasks": [TASK]}  # fmt: skip
    (prompts / "manifest.json").write_text(json.dumps({"kind": "test", "videos": [video]}))
    session = ServeSession(agent.run, saved, prompt_set=prompts, vlm=vlm, env_kwargs=ENV,
                           max_steps=STEPS, media=root / "media")  # fmt: skip
    with background_server(session) as url:
        yield url, root, agent


def _post(url: str, body: bytes, content_type: str) -> tuple[int, dict]:
    request = urllib.request.Request(url, body, {"Content-Type": content_type}, method="POST")
    try:
        with urllib.request.urlopen(request) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM and DRIVER):
        pytest.skip("no chromium/chromedriver (make test installs Debian's)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu"):
        options.add_argument(flag)
    options.add_argument("--window-size=1280,1600")
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    yield driver
    driver.quit()


def _loaded(driver, element_id: str) -> bool:
    return bool(
        driver.execute_script(
            "const i = document.getElementById(arguments[0]);"
            "return i !== null && i.complete && i.naturalWidth > 0;",
            element_id,
        )
    )


def _until(condition, what: str, timeout: float = WAIT):
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _message(driver) -> str:
    return driver.find_element("id", "message").text


def _error_shown(driver, expected: str) -> str:
    return _until(
        lambda: (
            expected in _message(driver)
            and "error" in driver.find_element("id", "message").get_attribute("class")
        ),
        f"the message {expected!r} (shown: {_message(driver)!r})",
    )


def test_the_page_grounds_a_prompt_runs_the_agent_and_refuses_bad_input(served, browser, tmp_path):
    from selenium.webdriver.support.ui import Select

    url, _, _ = served
    browser.get(url)
    _until(lambda: "domain reach" in browser.find_element("id", "run-info").text, "the run info")
    # a typed prompt: its goal picture, then the agent's rollout and its reward plot
    browser.find_element("id", "prompt").send_keys("go to the upper left corner")
    browser.find_element("id", "show-goal").click()
    _until(lambda: _loaded(browser, "goal-image"), "the goal image")
    Select(browser.find_element("id", "task")).select_by_value(TASK)
    browser.find_element("id", "run-agent").click()
    _until(lambda: _loaded(browser, "rollout-video"), "the rollout video")
    assert _loaded(browser, "reward-plot") and _loaded(browser, "goal-image")
    score = browser.find_element("id", "score").text
    assert score.startswith(f"{TASK}: return ") and f"over {STEPS} steps" in score
    assert browser.find_element("id", "comparison-table").text.count(TASK) == 1
    assert _loaded(browser, "comparison-chart-image")
    # bad input: each gets its message on the page, and the server keeps serving
    browser.find_element("id", "prompt").clear()
    browser.find_element("id", "show-goal").click()
    _error_shown(browser, "the prompt is empty")
    frames = np.zeros((8, 32, 32, 3), np.uint8)
    uploads = {
        "short.npy": (_npy(frames[:5]), "has 8 frames, this one has 5"),
        "flat.npy": (_npy(frames[..., 0]), "(8, H, W, 3) RGB"),
        "fake.gif": (b"this is not a picture", "not a readable GIF"),
        "notes.txt": (b"hello", "not a video prompt file"),
        "huge.npy": (b"0" * (MAX_UPLOAD_BYTES + 1024), "at most 8 MiB"),
    }
    for name, (content, expected) in uploads.items():
        path = tmp_path / name
        path.write_bytes(content)
        browser.find_element("id", "video").send_keys(str(path))
        browser.find_element("id", "show-goal").click()
        _error_shown(browser, expected)
        browser.find_element("id", "clear-video").click()
    # a prompt set's video, picked from the list
    Select(browser.find_element("id", "prompt-set")).select_by_value("video:corner")
    browser.execute_script("document.getElementById('goal').replaceChildren()")
    browser.find_element("id", "show-goal").click()
    _until(lambda: _loaded(browser, "goal-image"), "the prompt set video's goal image")
    Select(browser.find_element("id", "prompt-set")).select_by_value("")
    # a valid uploaded video still grounds
    path = tmp_path / "good.gif"
    path.write_bytes(_gif(np.random.default_rng(1).integers(0, 255, (8, 32, 32, 3), np.uint8)))
    browser.find_element("id", "video").send_keys(str(path))
    browser.execute_script("document.getElementById('goal').replaceChildren()")
    browser.find_element("id", "show-goal").click()
    _until(lambda: _loaded(browser, "goal-image"), "the video prompt's goal image")
    assert "error" not in browser.find_element("id", "message").get_attribute("class")


def test_a_second_rollout_while_one_runs_is_refused_and_the_server_lives_on(served):
    url, _, _ = served
    body = json.dumps({"prompt": "go left"}).encode()
    status, first = _post(f"{url}/api/rollout?task={TASK}", body, "application/json")
    assert status == 202 and first["state"] == "running"
    status, second = _post(f"{url}/api/rollout?task={TASK}", body, "application/json")
    assert status == 409 and second["error"].startswith("busy: job")
    status, bad = _post(f"{url}/api/rollout?task=cheetah-run", body, "application/json")
    assert status == 400 and "unknown task 'cheetah-run' for reach" in bad["error"]
    deadline = time.time() + WAIT
    while time.time() < deadline:
        with urllib.request.urlopen(f"{url}/api/jobs/{first['id']}") as response:
            job = json.loads(response.read())
        if job["state"] != "running":
            break
        time.sleep(0.1)
    assert job["state"] == "done" and job["result"]["steps"] == STEPS
    status, bad = _post(f"{url}/api/rollout?task={TASK}&seed=-1", body, "application/json")
    assert status == 400 and "seed must be a non-negative integer" in bad["error"]
    with urllib.request.urlopen(f"{url}/api/info") as response:
        assert json.loads(response.read())["domain"] == "reach"


def test_the_html_report_opens_with_every_image_loaded(served, browser):
    from founder_gym.cli.main import main

    _, root, agent = served
    out = root / "report" / "report.md"
    args = ["report", str(agent.run), "--agents", str(root / "agents" / "universal")]
    assert (
        main([*args, "--out", str(out), "--model", str(root / "mini.safetensors"), "--html"]) == 0
    )
    page = out.with_suffix(".html")
    assert page.is_file() and 'src="data:image/' in page.read_text()
    moved = root / "elsewhere.html"  # self-contained: it opens from anywhere
    shutil.copy(page, moved)
    browser.get(moved.as_uri())
    _until(lambda: browser.find_elements("tag name", "h1"), "the report's title")
    images = browser.execute_script(
        "return Array.from(document.images).map(i => [i.alt, i.complete && i.naturalWidth > 0]);"
    )
    assert images and all(ok for _, ok in images), images
    assert "missing]" not in browser.page_source
