"""One long kdcast call (a render, a tree build) on a worker thread (no bpy).

The worker runs ``work(progress)``, where kdcast calls ``progress(fraction)`` now and then and
stops (raising kdcast.Cancelled) once it returns False. kdcast releases the GIL while it works, so
Blender's UI keeps running; the main thread polls ``fraction`` and ``running`` from a modal timer
and reads ``result`` or ``error`` when the thread is done. The worker touches only this object
and what ``work`` holds (numpy arrays, kdcast objects): never bpy data.
"""

import threading


class BackgroundJob:
    def __init__(self, work, cancelled_type=None, name="kdcast job"):
        self.work = work
        self.cancelled_type = cancelled_type  # kdcast.Cancelled: how work reports a cancel
        self.fraction = 0.0
        self.cancelled = False
        self.result = None
        self.error = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        self._thread.start()

    def _run(self):
        try:
            self.result = self.work(self._progress)
        except BaseException as exc:  # handed to the main thread, which reports it
            self.error = exc

    def _progress(self, fraction):
        self.fraction = fraction
        return not self.cancelled

    @property
    def running(self):
        return self._thread.is_alive()

    def wait(self, timeout=None):
        """Wait for the worker; True once it has finished."""
        self._thread.join(timeout)
        return not self.running

    def cancel(self):
        """Ask kdcast to stop (at its next progress call) and wait for the thread."""
        self.cancelled = True
        self._thread.join()

    def was_cancelled(self):
        return self.cancelled_type is not None and isinstance(self.error, self.cancelled_type)
