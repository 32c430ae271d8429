"""Operators whose work runs in a worker thread (see estopmotion_addon/jobs.py)."""

import bpy

from ..estopmotion_addon.jobs import Job
from .base import EStopOperator, report_error


class JobOperator(EStopOperator):
    """``prepare(context)`` reads Blender and returns ``(work, finish)``: ``work(progress)``
    runs off the main thread and never touches bpy; ``finish(context, result)`` writes
    back on the main thread, only after success. From the UI the work runs with a
    progress bar and Esc cancels; in background mode (and from scripts) it blocks."""

    def run(self, context):
        work, finish = self.prepare(context)
        job = Job(work).run_blocking()
        if job.error is not None:
            raise job.error
        return finish(context, job.result)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            work, self._finish = self.prepare(context)
        except Exception as error:  # noqa: BLE001 - see report_error
            report_error(self, error)
            return {'CANCELLED'}
        self._job = Job(work).start()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type == 'ESC':
            self._job.cancel()
            return {'RUNNING_MODAL'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        wm = context.window_manager
        wm.progress_update(int(100 * self._job.fraction))
        context.workspace.status_text_set(f"{self._job.message} ({100 * self._job.fraction:.0f} %), Esc to cancel")
        if not self._job.done:
            return {'RUNNING_MODAL'}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        try:
            if self._job.error is not None:
                raise self._job.error
            return self._finish(context, self._job.result)
        except Exception as error:  # noqa: BLE001 - see report_error
            report_error(self, error, 'WARNING' if self._job.cancelled else 'ERROR')
            return {'CANCELLED'}
