"""Starts `colonray view` on a free loopback port and reads the URL it prints."""
import os
import re
import signal
import subprocess
import threading
import time
import urllib.parse


class Viewer:
    def __init__(self, colonray, scene, bookmarks, timeout=600, extra=()):
        args = [colonray, "view", str(scene), "--port", "0", "--bookmarks", str(bookmarks), *extra]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.stderr = []
        threading.Thread(target=lambda: [self.stderr.append(l) for l in self.proc.stderr], daemon=True).start()
        self.url = None
        deadline = time.time() + timeout
        while time.time() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                if self.proc.poll() is not None:
                    raise RuntimeError(f"colonray view exited with {self.proc.returncode}: {''.join(self.stderr)}")
                continue
            m = re.search(r"(http://\S+)", line)
            if m:
                self.url = m.group(1)
                break
        if not self.url:
            raise RuntimeError("colonray view printed no URL")
        threading.Thread(target=lambda: [None for _ in self.proc.stdout], daemon=True).start()
        parts = urllib.parse.urlsplit(self.url)
        self.origin = f"{parts.scheme}://{parts.netloc}"
        self.token = urllib.parse.parse_qs(parts.query)["token"][0]

    def stop(self):
        """SIGTERM; returns the exit status (a sanitizer report would make it non-zero)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode
