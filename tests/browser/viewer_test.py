#!/usr/bin/env python3
"""The viewer in a real browser: Debian's chromium, headless, over the
DevTools protocol. Loads the page, moves the camera by keyboard and mouse, switches
shading models from the generated controls, waits for refined frames, saves a
bookmark and checks that `colonray render` of it equals the frame the page shows
(decoded pixels, exactly), reloads it; checks that requests without the token are
refused and that paths outside the allowed folders are not served.

usage: viewer_test.py --colonray BIN --work DIR
"""
import argparse
import base64
import json
import os
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy
import skimage.io

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cdp import Browser  # noqa: E402
from viewer_process import Viewer  # noqa: E402

# A small phantom with per-pixel AO: the first frame has 1 sample, then 4, then 16.
SCENE = """[volume.phantom]
size = "small"
seed = 3

[camera]
width = 160
height = 128
fov = 70.0

[ao]
samples = 16
max_distance = 8.0
"""

failures = []


def check(condition, message):
    print(("ok   " if condition else "FAIL ") + message, flush=True)
    if not condition:
        failures.append(message)


def status_of(url, headers=None):
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def pixels(png_bytes_or_path):
    a = skimage.io.imread(png_bytes_or_path) if isinstance(png_bytes_or_path, str) else \
        skimage.io.imread(png_bytes_or_path, plugin="imageio")
    return numpy.asarray(a)[..., :3]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--colonray", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--timeout", type=float, default=240, help="seconds per wait for a refined frame")
    args = ap.parse_args()
    work = os.path.abspath(args.work)
    shutil.rmtree(work, ignore_errors=True)
    scene_dir = os.path.join(work, "case")
    os.makedirs(scene_dir)
    with open(os.path.join(scene_dir, "small.toml"), "w") as f:
        f.write(SCENE)
    with open(os.path.join(work, "outside.txt"), "w") as f:
        f.write("not for the viewer")
    with open(os.path.join(scene_dir, "notes.txt"), "w") as f:
        f.write("inside")
    bookmarks = os.path.join(work, "bookmarks")

    viewer = Viewer(args.colonray, os.path.join(scene_dir, "small.toml"), bookmarks)
    browser = None
    try:
        base, token = viewer.origin, viewer.token
        check(viewer.url.startswith("http://127.0.0.1:"), f"binds loopback by default: {viewer.url}")
        # --- token ---
        check(status_of(f"{base}/")[0] == 403, "the page without the token is refused (403)")
        check(status_of(f"{base}/api/session")[0] == 403, "the API without the token is refused (403)")
        check(status_of(f"{base}/api/session?token={'0' * len(token)}")[0] == 403, "a wrong token is refused (403)")
        check(status_of(f"{base}/api/session", {"X-Colonray-Token": token})[0] == 200, "the token header is accepted")
        # --- files: inside the scene folder yes, outside no ---
        check(status_of(f"{base}/files/scene/notes.txt?token={token}") == (200, b"inside"),
              "a file in the scene's folder is served")
        for path in ("../outside.txt", "..%2Foutside.txt", "%2E%2E/outside.txt", "sub/../../outside.txt",
                     "..%2F..%2F..%2F..%2Fetc%2Fpasswd", "/etc/passwd", "%2Fetc%2Fpasswd"):
            code, body = status_of(f"{base}/files/scene/{path}?token={token}")
            check(code != 200 and b"not for the viewer" not in body and b"root:" not in body,
                  f"/files/scene/{path} is not served (HTTP {code})")
        code, _ = status_of(f"{base}/files/bookmarks/../case/small.toml?token={token}")
        check(code != 200, f"the bookmark route does not reach the scene folder through .. (HTTP {code})")
        # --- bounded requests, validated values ---
        req = urllib.request.Request(f"{base}/api/frame?token={token}", data=b"x" * (1 << 20), method="POST")
        try:
            urllib.request.urlopen(req, timeout=30)
            code = 200
        except urllib.error.HTTPError as e:
            code = e.code
        except (ConnectionError, urllib.error.URLError):
            code = "closed"
        check(code in (413, "closed"), f"a 1 MiB request body is refused ({code})")

        # --- the page ---
        browser = Browser(os.path.join(work, "profile"))
        browser.call("Page.enable")
        browser.call("Page.navigate", url=viewer.url)
        browser.wait_for("window.colonray && window.colonray.refined", args.timeout, "the first refined frame")
        last = browser.evaluate("window.colonray.last.header")
        check(last["samples"] == 16 and last["final"], f"the refined frame has the scene's 16 AO samples: {last['samples']}")
        stats = browser.evaluate("window.colonray.stats")
        check(stats["frames"] >= 3, f"progressive: 1, 4, 16 samples arrive as separate frames ({stats['frames']} frames)")
        check(browser.evaluate("document.getElementById('status').textContent").find("16/16 AO samples") >= 0,
              "the status line shows the sample count")
        check(browser.evaluate("document.cookie") == "", "the token cookie is HttpOnly")

        # The camera flies along the centerline (no pose in the scene).
        check(browser.evaluate("window.colonray.state.camera.mode") == "path", "the camera starts on the centerline")
        first_png = browser.evaluate("window.colonray.last.png[0]")
        for _ in range(3):
            browser.key("w", "KeyW", 87)
        browser.wait_for("window.colonray.state.camera.s > 5.9 && window.colonray.refined", args.timeout,
                         "a refined frame after three steps forward")
        check(browser.evaluate("window.colonray.last.png[0]") != first_png, "flying forward changes the frame")
        box = browser.evaluate("(() => { const r = document.querySelector('#frames canvas').getBoundingClientRect();"
                               " return [r.x + r.width / 2, r.y + r.height / 2]; })()")
        browser.drag(box[0], box[1], box[0] + 40, box[1] - 20)
        browser.wait_for("window.colonray.state.camera.yaw !== 0 && window.colonray.refined", args.timeout,
                         "a refined frame after a mouse drag")
        check(abs(browser.evaluate("window.colonray.state.camera.pitch")) > 0, "dragging the mouse looks up/down")
        # Free camera, then a step.
        browser.evaluate("(() => { const s = document.getElementById('camera-mode'); s.value = 'free';"
                         " s.dispatchEvent(new Event('change')); })()")
        browser.wait_for("window.colonray.state.camera.mode === 'free' && window.colonray.refined", args.timeout,
                         "the free camera's frame")
        browser.key("d", "KeyD", 68)
        browser.wait_for("window.colonray.state.camera.forward && window.colonray.refined", args.timeout,
                         "a refined frame after a free-camera step")

        # --- models from the generated controls ---
        models = browser.evaluate("[...document.getElementById('ctl-shading.model').options].map(o => o.value)"
                                  ".filter(v => v)")
        check(len(models) == 8 and "transparency" in models and "curvature" in models,
              f"every shading model of the scene reference is a choice: {models}")
        pngs = {}
        for model in ("curvature", "threshold_projection", "viewforum"):
            browser.evaluate("(() => { const s = document.getElementById('ctl-shading.model');"
                             f" s.value = '{model}'; s.dispatchEvent(new Event('change')); }})()")
            browser.wait_for(f"window.colonray.refined && window.colonray.last.view.sets['shading.model'] === '\"{model}\"'",
                             args.timeout, f"a refined frame of shading.model = {model}")
            pngs[model] = browser.evaluate("window.colonray.last.png[0]")
        check(len(set(pngs.values())) == 3, "three models give three different frames")
        # A bad value is refused with the scene reader's message, naming the key.
        browser.evaluate("(() => { const s = document.getElementById('ctl-ao.samples'); s.value = '0';"
                         " s.dispatchEvent(new Event('change')); })()")
        browser.wait_for("!document.getElementById('error').hidden", 30, "the error for ao.samples = 0")
        err = browser.evaluate("document.getElementById('error').textContent")
        check("ao.samples" in err, f"the error names the key: {err!r}")
        browser.evaluate("(() => { const s = document.getElementById('ctl-ao.samples'); s.value = '8';"
                         " s.dispatchEvent(new Event('change')); })()")
        browser.wait_for("window.colonray.refined && window.colonray.last.header.samples === 8 &&"
                         " document.getElementById('error').hidden", args.timeout, "the frame with ao.samples = 8")

        # --- reference side by side, split and difference ---
        for mode in ("side", "split"):
            browser.evaluate(f"(() => {{ const s = document.getElementById('mode'); s.value = '{mode}';"
                             " s.dispatchEvent(new Event('change')); })()")
            browser.wait_for(f"window.colonray.refined && window.colonray.last.view.mode === '{mode}'", args.timeout,
                             f"the {mode} view")
            labels = browser.evaluate("window.colonray.last.labels")
            canvases = browser.evaluate("document.querySelectorAll('#frames canvas').length")
            check(labels == ["mesh", "implicit"] and canvases == (2 if mode == "side" else 1),
                  f"{mode} view: {labels} on {canvases} canvas(es)")
        browser.evaluate("(() => { const s = document.getElementById('mode'); s.value = 'difference';"
                         " s.dispatchEvent(new Event('change')); })()")
        browser.wait_for("window.colonray.refined && window.colonray.last.header.metrics", args.timeout,
                         "the difference view")
        diff = browser.evaluate("window.colonray.last")
        check(diff["labels"] == ["mesh", "implicit", "difference"], f"difference view images: {diff['labels']}")
        check(browser.evaluate("document.getElementById('metrics').textContent").find("depth error") >= 0,
              "the difference view shows compare's numbers")
        browser.evaluate("(() => { const s = document.getElementById('mode'); s.value = 'single';"
                         " s.dispatchEvent(new Event('change')); })()")
        browser.wait_for("window.colonray.refined && window.colonray.last.labels.length === 1", args.timeout,
                         "back to the single view")

        # --- a new input cancels the old view's refinement ---
        browser.evaluate("window.colonray.stats.finalMs = []")
        for _ in range(4):
            browser.key("w", "KeyW", 87)
        browser.wait_for("window.colonray.refined", args.timeout, "the refined frame after four quick steps")
        time.sleep(0.5)
        finals = browser.evaluate("window.colonray.stats.finalMs.length")
        check(finals <= 2, f"quick inputs are not all refined: {finals} refined frames for 4 inputs")

        # --- bookmark: save, render, compare, reload ---
        shown = base64.b64decode(browser.evaluate("window.colonray.last.png[0]"))
        browser.evaluate("document.getElementById('bookmark-name').value = 'browser1'")
        browser.evaluate("document.getElementById('bookmark-save').click()")
        browser.wait_for("window.colonray.savedBookmark", 30, "the saved bookmark")
        bookmark = browser.evaluate("window.colonray.savedBookmark")
        check(bookmark == os.path.join(bookmarks, "browser1.toml"), f"bookmark file {bookmark}")
        rendered = os.path.join(work, "render.png")
        r = subprocess.run([args.colonray, "render", bookmark, "-o", rendered, "-q"], capture_output=True, text=True)
        check(r.returncode == 0, f"colonray render of the bookmark: {r.stderr.strip()}")
        with open(os.path.join(work, "shown.png"), "wb") as f:
            f.write(shown)
        a, b = pixels(os.path.join(work, "shown.png")), pixels(rendered)
        check(a.shape == b.shape and numpy.array_equal(a, b),
              f"colonray render of the bookmark equals the frame shown ({a.shape}, "
              f"{int(numpy.count_nonzero(numpy.any(a != b, axis=-1))) if a.shape == b.shape else 'n/a'} pixels differ)")
        check(browser.evaluate("[...document.querySelectorAll('#bookmarks button')].map(b => b.textContent)")
              == ["browser1"], "the bookmark is listed")
        # Move away, then reload the bookmark from the list.
        browser.key("s", "KeyS", 83)
        browser.wait_for("window.colonray.refined", args.timeout, "the frame after moving away")
        browser.evaluate("document.querySelector('#bookmarks button').click()")
        browser.wait_for("window.colonray.refined && window.colonray.last.view.camera.look_at", args.timeout,
                         "the reloaded bookmark's frame")
        reloaded = base64.b64decode(browser.evaluate("window.colonray.last.png[0]"))
        with open(os.path.join(work, "reloaded.png"), "wb") as f:
            f.write(reloaded)
        check(numpy.array_equal(pixels(os.path.join(work, "reloaded.png")), b), "the reloaded bookmark shows the same frame")
        code, body = status_of(f"{base}/files/bookmarks/browser1.toml?token={token}")
        check(code == 200 and b"[camera]" in body, "the bookmark file is served from the bookmark folder")
    except Exception:
        # What the page showed, for the failure report.
        if browser:
            try:
                print("page status:", browser.evaluate("document.getElementById('status').textContent"),
                      "| error:", browser.evaluate("document.getElementById('error').textContent"),
                      "| stats:", json.dumps(browser.evaluate("window.colonray.stats")), file=sys.stderr)
            except Exception as e:  # noqa: BLE001
                print(f"(the page could not be read: {e})", file=sys.stderr)
        print("".join(viewer.stderr)[-4000:], file=sys.stderr)
        raise
    finally:
        if browser:
            browser.close()
        status = viewer.stop()
        stderr = "".join(viewer.stderr)
        check(status in (0, -15, 143) and "ERROR: AddressSanitizer" not in stderr and "runtime error" not in stderr,
              f"colonray view stopped cleanly (status {status})")
        if failures:
            print(stderr[-4000:], file=sys.stderr)
    if failures:
        print(f"{len(failures)} check(s) failed", file=sys.stderr)
        return 1
    print("all browser checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
