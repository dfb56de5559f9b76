"""Blender 3.4's real window on a private virtual display, driven the way a person drives it.

``BlenderWindow.start()`` starts Xvfb on a display number Xvfb picks itself (``-displayfd``),
installs the add-on zip into a throwaway user folder (BLENDER_USER_CONFIG / _SCRIPTS /
_DATAFILES, splash off) with a background Blender, and starts Blender with a window on Mesa's
software OpenGL and the command channel (window_channel.py). The tests then

- press keys and click with xdotool (``click``, ``key``, ``drag``),
- look at the screen (``screenshot``: the whole X screen as an (H, W, 3) uint8 array),
- inspect and prepare Blender's state through the channel (``call``), and
- read what the operators reported (the Info editor's log: ``reports``).
"""

import itertools
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))

TOOLS = {"Xvfb": "xvfb", "xdotool": "xdotool", "import": "imagemagick"}


class WindowError(RuntimeError):
    """The window could not be started, or Blender stopped answering."""


class ChannelTimeout(WindowError):
    """Blender did not answer a channel request in time: its event loop is not running."""


def missing_tools():
    """The apt packages whose programs this suite needs and cannot find."""
    return sorted({package for tool, package in TOOLS.items() if shutil.which(tool) is None})


def _start_xvfb(width, height, log):
    """Xvfb on the first free display (it writes the number it took to the fd we pass)."""
    read_end, write_end = os.pipe()
    process = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_end), "-screen", "0", "{}x{}x24".format(width, height),
         "-nolisten", "tcp", "-noreset"],
        pass_fds=(write_end,), stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    os.close(write_end)
    number = b""
    deadline = time.monotonic() + 30
    with os.fdopen(read_end, "rb", buffering=0) as pipe:
        while not number.endswith(b"\n") and time.monotonic() < deadline:
            chunk = pipe.read(1)
            if not chunk:
                break
            number += chunk
    if not number.strip().isdigit():
        process.kill()
        raise WindowError("Xvfb did not report a display number (see its log)")
    return process, ":" + number.decode().strip()


INSTALL_SCRIPT = """
import bpy, sys
zip_path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
bpy.ops.preferences.addon_enable(module="kdcast_blender")
bpy.context.preferences.view.show_splash = False
bpy.ops.wm.save_userpref()
"""


class BlenderWindow:
    def __init__(self, blender, addon_zip, workdir=None, size=(1600, 1200), shots=None):
        self.blender = blender
        self.addon_zip = addon_zip
        self.size = size
        self.workdir = workdir or tempfile.mkdtemp(prefix="kdcast-ui-")
        self.shots = shots or os.path.join(self.workdir, "shots")
        self.channel = os.path.join(self.workdir, "channel")
        self.display = None
        self._xvfb = None
        self._blender = None
        self._requests = itertools.count()
        self._log_path = os.path.join(self.workdir, "blender.log")
        self._viewport = None
        self._pointer = None

    # -- start / stop ----------------------------------------------------------------------
    def _environment(self):
        env = dict(os.environ)
        for name in ("config", "scripts", "datafiles"):
            os.makedirs(os.path.join(self.workdir, name), exist_ok=True)
        env.update(BLENDER_USER_CONFIG=os.path.join(self.workdir, "config"),
                   BLENDER_USER_SCRIPTS=os.path.join(self.workdir, "scripts"),
                   BLENDER_USER_DATAFILES=os.path.join(self.workdir, "datafiles"),
                   LIBGL_ALWAYS_SOFTWARE="1", KDCAST_UI_CHANNEL=self.channel)
        if self.display:
            env["DISPLAY"] = self.display
        return env

    def install_addon(self):
        """Install and enable the zip in the throwaway user folder, as Preferences > Install does."""
        script = os.path.join(self.workdir, "install_addon.py")
        with open(script, "w") as handle:
            handle.write(INSTALL_SCRIPT)
        completed = subprocess.run(
            [self.blender, "-b", "--python-exit-code", "1", "-P", script, "--", self.addon_zip],
            env=self._environment(), capture_output=True, text=True, timeout=120)
        installed = os.path.join(self.workdir, "scripts", "addons", "kdcast_blender")
        if completed.returncode != 0 or not os.path.isdir(installed):
            raise WindowError("installing {} failed:\n{}\n{}".format(
                self.addon_zip, completed.stdout[-3000:], completed.stderr[-3000:]))

    def start(self, timeout=120):
        os.makedirs(self.channel, exist_ok=True)
        os.makedirs(self.shots, exist_ok=True)
        self.install_addon()
        xvfb_log = open(os.path.join(self.workdir, "xvfb.log"), "wb")
        self._xvfb, self.display = _start_xvfb(*self.size, xvfb_log)
        log = open(self._log_path, "wb")
        width, height = self.size
        self._blender = subprocess.Popen(
            [self.blender, "--window-geometry", "0", "0", str(width), str(height),
             "--python", os.path.join(HERE, "window_channel.py")],
            env=self._environment(), stdout=log, stderr=subprocess.STDOUT, cwd=self.workdir,
            start_new_session=True)
        deadline = time.monotonic() + timeout
        while True:
            if self._blender.poll() is not None:
                raise WindowError("Blender exited with status {} while starting:\n{}".format(
                    self._blender.returncode, self.log()[-3000:]))
            try:
                layout = self.call("window_layout", timeout=5)
                break
            except ChannelTimeout:
                if time.monotonic() > deadline:
                    raise
        if not layout["addon_enabled"]:
            raise WindowError("the installed add-on is not enabled in the window's Blender")
        self.wait_until_still(timeout=60)
        return layout

    def stop(self):
        for process in (self._blender, self._xvfb):
            if process is not None and process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()
        self._blender = self._xvfb = None

    def alive(self):
        return self._blender is not None and self._blender.poll() is None

    # -- the channel -----------------------------------------------------------------------
    def call(self, function, *args, timeout=30, **kwargs):
        """Run ``in_blender.function(*args, **kwargs)`` inside Blender; its JSON result."""
        name = "{:06d}".format(next(self._requests))
        request = os.path.join(self.channel, name + ".request.json")
        reply = os.path.join(self.channel, name + ".reply.json")
        with open(request + ".tmp", "w") as handle:
            json.dump(dict(function=function, args=args, kwargs=kwargs), handle)
        os.replace(request + ".tmp", request)
        deadline = time.monotonic() + timeout
        while not os.path.exists(reply):
            if time.monotonic() > deadline:
                # Withdraw the request so a late Blender does not run it in the next test.
                try:
                    os.remove(request)
                except FileNotFoundError:
                    self._wait_reply(reply, 60)
                    os.remove(reply)
                raise ChannelTimeout("Blender did not answer {}() within {} s".format(
                    function, timeout))
            if not self.alive():
                raise WindowError("Blender is gone:\n" + self.log()[-3000:])
            time.sleep(0.02)
        with open(reply) as handle:
            answer = json.load(handle)
        os.remove(reply)
        if "error" in answer:
            raise WindowError("in Blender, {}() failed:\n{}".format(function, answer["error"]))
        return answer["value"]

    def _wait_reply(self, reply, timeout):
        deadline = time.monotonic() + timeout
        while not os.path.exists(reply) and time.monotonic() < deadline:
            time.sleep(0.05)

    def responds_within(self, seconds):
        """Whether Blender's event loop answers a trivial request within ``seconds``."""
        try:
            self.call("clipboard", timeout=seconds)
            return True
        except ChannelTimeout:
            return False

    def note(self, line):
        """Append a line to the harness's own log (workdir/harness.log), for post-mortems."""
        with open(os.path.join(self.workdir, "harness.log"), "a") as handle:
            handle.write("{:.2f} {}\n".format(time.monotonic(), line))

    # -- what Blender printed ---------------------------------------------------------------
    def log(self):
        with open(self._log_path, "rb") as handle:
            return handle.read().decode("utf-8", "replace")

    def log_mark(self):
        """A mark for reports(): how many reports the window has shown so far."""
        return len(self.call("info_reports"))

    def reports(self, since=0):
        """The report messages the window showed after ``since`` (a log_mark()), from the Info
        editor's log (which also lists each operator's Python command)."""
        return self.call("info_reports")[since:]

    # -- the screen ------------------------------------------------------------------------
    def _x(self, *args, check=True):
        return subprocess.run(args, env=self._environment(), capture_output=True, check=check)

    def screenshot(self, name=None):
        """The whole screen as an (H, W, 3) uint8 array; also saved as shots/NAME.png if named."""
        width, height = self.size
        raw = self._x("import", "-window", "root", "-depth", "8", "rgb:-").stdout
        image = np.frombuffer(raw, np.uint8).reshape(height, width, 3)
        if name:
            self.save(image, name)
        return image

    def save(self, image, name):
        import png_file  # blender_scripts/png_file.py: numpy + zlib only
        path = os.path.join(self.shots, name + ".png")
        png_file.write_png(path, image)
        return path

    def readme_shot(self, image, name):
        """Save ``image`` as NAME.png in the folder KDCAST_UI_SCREENSHOTS names (relative to the
        repository, e.g. docs/ui: the README's pictures), when it is set; the path or None."""
        folder = os.environ.get("KDCAST_UI_SCREENSHOTS")
        if not folder:
            return None
        import png_file
        folder = os.path.join(REPO, folder)
        os.makedirs(folder, exist_ok=True)
        path = os.path.join(folder, name + ".png")
        png_file.write_png(path, image)
        return path

    def sync(self, timeout=10.0):
        """Return once Blender has handled the input sent so far and drawn the result: two
        channel round trips (timers run at the start of an event-loop pass, drawing at its end)."""
        for _ in range(2):
            try:
                self.call("clipboard", timeout=timeout)
            except ChannelTimeout:
                return False
        return True

    def wait_until_still(self, timeout=10.0, quiet=0.4, interval=0.1):
        """After sync(), screenshots until the screen has not changed for ``quiet`` seconds.

        (Software GL draws slowly: two equal frames in a row can still be mid-animation.)
        """
        deadline = time.monotonic() + timeout
        self.sync(timeout=timeout)
        previous = self.screenshot()
        still_since = time.monotonic()
        while True:
            time.sleep(interval)
            shot = self.screenshot()
            now = time.monotonic()
            if not np.array_equal(shot, previous):
                previous, still_since = shot, now
            elif now - still_since >= quiet:
                return shot
            if now > deadline:
                return shot

    # -- input -----------------------------------------------------------------------------
    def move(self, x, y, settle=0.1):
        """Move the pointer, in two steps: Blender on software GL wants a motion first."""
        self._x("xdotool", "mousemove", str(int(x) - 3), str(int(y) - 2))
        time.sleep(0.05)
        self._x("xdotool", "mousemove", str(int(x)), str(int(y)))
        self._pointer = (int(x), int(y))
        time.sleep(settle)

    def click(self, x, y, button=1):
        """Move there, let Blender take in the motion (a press it has not seen the pointer
        arrive for can go astray while it is busy drawing), press and release."""
        self.move(x, y)
        self.sync()
        self.press_here(button)

    def press_here(self, button=1):
        """Press and release a mouse button where the pointer is."""
        self._x("xdotool", "mousedown", str(button))
        time.sleep(0.08)
        self._x("xdotool", "mouseup", str(button))
        time.sleep(0.3)

    def drag(self, start, end, button=1, steps=12):
        self.move(*start)
        self.sync()
        self._x("xdotool", "mousedown", str(button))
        time.sleep(0.2)
        for i in range(1, steps + 1):
            x = start[0] + (end[0] - start[0]) * i / steps
            y = start[1] + (end[1] - start[1]) * i / steps
            self._x("xdotool", "mousemove", str(int(round(x))), str(int(round(y))))
            time.sleep(0.04)
        time.sleep(0.3)
        self._x("xdotool", "mouseup", str(button))
        self._pointer = tuple(int(v) for v in end)
        time.sleep(0.4)

    def key(self, *keys):
        """Press keys (xdotool names: "n", "Escape", "ctrl+c"); they go to the area under the pointer."""
        for name in keys:
            self._x("xdotool", "key", name)
            time.sleep(0.15)

    def pointer_away(self):
        """Park the pointer over an empty corner of the 3D Viewport, so nothing shows hover."""
        if self._viewport is None:
            self._viewport = self.call("viewport_rect")
        parking = (self._viewport[0] + 80, self._viewport[3] - 30)
        if self._pointer != parking:
            self.move(*parking)
