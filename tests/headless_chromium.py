"""Screenshots of an HTML file in headless Chromium, driven over the
DevTools protocol on a pipe (``--remote-debugging-pipe``: JSON messages,
each ended by a NUL byte, read on the browser's fd 3 and written on its
fd 4), so no port is opened and nothing beyond the standard library is
needed.

The page plays in real time: after its load event the screenshot waits
until a JavaScript condition holds (polled), then for two animation frames
to be drawn, so a slow machine makes it later, not wrong.  (Chromium's
``--virtual-time-budget`` with ``--screenshot`` hung now and then on a
loaded machine.)"""

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import time

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu",
    "--disable-background-networking", "--no-first-run",
    "--disable-component-update", "--disable-sync", "--disable-quic",
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
]


class ChromiumError(RuntimeError):
    """The browser did not answer in time, or answered with an error."""


class _Pipe:
    """One DevTools session on a browser started with a debugging pipe."""

    def __init__(self, args, deadline):
        # The browser's ends become fds 3 and 4 in the child (after
        # subprocess has closed the others, hence close_fds=False: the
        # fds Python opens are not inheritable anyway).
        to_browser_r, self._out = os.pipe()
        self._in, from_browser_w = os.pipe()

        def child_fds():
            high_r = fcntl.fcntl(to_browser_r, fcntl.F_DUPFD, 10)
            high_w = fcntl.fcntl(from_browser_w, fcntl.F_DUPFD, 10)
            os.dup2(high_r, 3)
            os.dup2(high_w, 4)

        try:
            self.process = subprocess.Popen(
                args, close_fds=False, preexec_fn=child_fds,
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL)
        finally:
            os.close(to_browser_r)
            os.close(from_browser_w)
        self._deadline = deadline
        self._buffer = b""
        self._next_id = 0
        self._events = set()
        self.session = None

    def close(self):
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        os.close(self._out)
        os.close(self._in)

    def _message(self):
        """The next message from the browser (a dict)."""
        while b"\0" not in self._buffer:
            left = self._deadline - time.monotonic()
            if left <= 0:
                raise ChromiumError("no answer before the deadline")
            ready, _, _ = select.select([self._in], [], [], left)
            if ready:
                chunk = os.read(self._in, 1 << 20)
                if not chunk:
                    raise ChromiumError("the browser closed its pipe")
                self._buffer += chunk
        text, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(text)

    def call(self, method, **params):
        """Sends a command (to the page's session once attached) and returns
        its result; the names of events that arrive meanwhile are kept."""
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params}
        if self.session is not None:
            message["sessionId"] = self.session
        os.write(self._out, json.dumps(message).encode() + b"\0")
        while True:
            answer = self._message()
            if answer.get("id") == self._next_id:
                if "error" in answer:
                    raise ChromiumError(f"{method}: {answer['error']}")
                return answer.get("result", {})
            if "method" in answer:
                self._events.add(answer["method"])

    def evaluate(self, expression):
        """The value of a JavaScript expression in the page (a promise is
        awaited)."""
        answer = self.call("Runtime.evaluate", expression=expression,
                           returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in answer:
            raise ChromiumError(f"{expression}: {answer['exceptionDetails']}")
        return answer["result"].get("value")

    def wait_for(self, event):
        """Returns once the browser has sent the event named ``event``."""
        while event not in self._events:
            self._events.add(self._message().get("method"))


#: Two animation frames drawn: the page's last changes are on screen.
TWO_FRAMES = ("new Promise(done => requestAnimationFrame("
              "() => requestAnimationFrame(() => done(true))))")


def screenshot(html, png, profile, size, until="true", timeout_s=60.0):
    """Writes ``png``: the ``size`` (width, height px) viewport of ``html``
    once, after its load event, the JavaScript expression ``until`` is true
    (polled every 0.1 s) and two more frames have been drawn.  Raises
    ChromiumError when the browser does not finish within ``timeout_s``
    (real time)."""
    width, height = size
    pipe = _Pipe([CHROMIUM, *FLAGS, f"--user-data-dir={profile}",
                  f"--window-size={width},{height}",
                  "--remote-debugging-pipe", "about:blank"],
                 time.monotonic() + timeout_s)
    try:
        pages = [t["targetId"] for t in pipe.call(
            "Target.getTargets")["targetInfos"] if t["type"] == "page"]
        # (The first tab may not be there yet: then open one.)
        target = pages[0] if pages else pipe.call(
            "Target.createTarget", url="about:blank")["targetId"]
        pipe.session = pipe.call("Target.attachToTarget", targetId=target,
                                 flatten=True)["sessionId"]
        pipe.call("Emulation.setDeviceMetricsOverride", width=width,
                  height=height, deviceScaleFactor=1, mobile=False)
        pipe.call("Page.enable")
        pipe.call("Page.navigate", url=html.as_uri())
        pipe.wait_for("Page.loadEventFired")
        while not pipe.evaluate(until):
            time.sleep(0.1)
        pipe.evaluate(TWO_FRAMES)
        data = pipe.call("Page.captureScreenshot", format="png")["data"]
        png.write_bytes(base64.b64decode(data))
    finally:
        pipe.close()
