"""Ctrl-C during a long render, and the GIL during native work."""

import os
import signal
import threading

import numpy as np

import colonray
from conftest import SMALL_SCENE

# Per-pixel AO with many samples on the implicit path at 1024 x 1024: minutes of work
# on these machines, so a render that ignored Ctrl-C would run into ctest's timeout.
LONG = {"width": 1024, "height": 1024}


def long_render_session() -> colonray.Session:
    scene = colonray.Scene.from_toml(SMALL_SCENE, name="small")
    scene.set("ao.enabled", True).set("ao.samples", 1024)
    return colonray.Session(scene)


def test_ctrl_c_interrupts_a_render_and_the_session_stays_usable():
    session = long_render_session()
    before = session.render(aovs=["depth"])  # builds the stages; the long render only traces
    # Python's own handler, whatever the runner left (a parent may ignore SIGINT).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        interrupted = False
        try:
            session.render(path="implicit", camera=LONG, aovs=[])
        except KeyboardInterrupt:
            interrupted = True
        assert interrupted, "the render should have been interrupted"
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    after = session.render(aovs=["depth"])
    np.testing.assert_array_equal(after["srgb"], before["srgb"])
    np.testing.assert_array_equal(after["depth"], before["depth"])


def test_other_python_threads_run_while_a_render_works():
    session = long_render_session()
    session.set("ao.samples", 64)
    session.render(aovs=[])  # stages built; the next render is all native tracing
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)
            stop.wait(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    try:
        session.render(camera={"width": 256, "height": 256}, aovs=[])
        during = len(ticks)
    finally:
        stop.set()
        counter.join()
    # With the GIL held for the whole render the counter could not have ticked more than
    # once or twice; released, it ticks every millisecond of the render.
    assert during > 5, f"the counter ticked {during} times during the render"
