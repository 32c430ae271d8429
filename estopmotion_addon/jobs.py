"""Long core computations off Blender's main thread, with progress and cancel.

The worker never touches bpy: the operator reads everything it needs first,
the job computes, and the operator writes the result back on the main thread.
In background mode (``blender -b``, tests) timers and modal handlers never run,
so the same work runs blocking instead.
"""

import threading


class Job:
    """Runs ``work(progress)`` in a thread; ``progress(fraction, message)`` returns False once cancelled."""

    def __init__(self, work):
        self._work = work
        self._cancelled = threading.Event()
        self._thread = None
        self.fraction, self.message = 0.0, ""
        self.result = self.error = None

    def _progress(self, fraction, message):
        self.fraction, self.message = float(fraction), message
        return not self._cancelled.is_set()

    def _run(self):
        try:
            self.result = self._work(self._progress)
        except BaseException as error:  # handed to the main thread, which reports or re-raises it
            self.error = error

    def start(self):
        self._thread = threading.Thread(target=self._run, name="E-StopMotion job", daemon=True)
        self._thread.start()
        return self

    def run_blocking(self):
        self._run()
        return self

    def cancel(self):
        self._cancelled.set()

    @property
    def cancelled(self):
        return self._cancelled.is_set()

    @property
    def done(self):
        return self._thread is None or not self._thread.is_alive()

    def wait(self, timeout=None):
        if self._thread is not None:
            self._thread.join(timeout)
