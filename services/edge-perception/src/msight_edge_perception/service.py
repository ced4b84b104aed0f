"""The edge-perception service loop: one reader thread per camera, camera status, presence.

Contract: ``EdgeService.run(stop)`` blocks until ``stop`` is set; a camera whose source fails
is reported ``down`` in its status and the others go on.
"""

from __future__ import annotations

import logging
import threading
import time

from msight_edge_perception import __version__
from msight_edge_perception.settings import EdgeSettings
from msight_edge_perception.sources import Frame, SourceCounters, open_source
from msight_shared import keys
from msight_shared.contracts import CameraState, CameraStatus
from msight_shared.presence import declare_presence
from msight_shared.site import SiteConfig, load_site
from msight_shared.zenoh_config import open_session

log = logging.getLogger(__name__)


class CameraWorker:
    """Reads one camera's frames in its own thread and keeps the latest one."""

    def __init__(self, camera_id: str, source) -> None:  # noqa: ANN001
        self.camera_id = camera_id
        self.source = source
        self.counters: SourceCounters = source.counters if source is not None else SourceCounters()
        self.latest: Frame | None = None
        self.error = "" if source is not None else "no source configured"
        self._thread: threading.Thread | None = None

    def start(self, stop: threading.Event) -> None:
        if self.source is None:
            return
        self._thread = threading.Thread(target=self._loop, args=(stop,), name=f"camera-{self.camera_id}", daemon=True)
        self._thread.start()

    def _loop(self, stop: threading.Event) -> None:
        try:
            for frame in self.source.frames(stop):
                self.latest = frame
        except Exception as exc:  # a broken source must not take the service down
            log.exception("camera %s: source failed", self.camera_id)
            self.error = f"source failed: {exc}"

    def status(self, site_id: str, timeout_s: float) -> CameraStatus:
        now = time.time_ns()
        with self.counters.lock:
            frames_in, skipped, last = self.counters.frames_in, self.counters.frames_skipped, self.counters.last_frame_ns
            last_error = self.counters.last_error
        if last is None or now - last > timeout_s * 1e9:
            state = CameraState.DOWN
        elif skipped and last_error:
            state = CameraState.DEGRADED
        else:
            state = CameraState.OK
        message = self.error or last_error
        return CameraStatus(site_id=site_id, camera_id=self.camera_id, time_ns=now, state=state,
                            frames_in=frames_in, frames_skipped=skipped, last_frame_ns=last, message=message[:500])  # fmt: skip


def build_workers(site: SiteConfig) -> list[CameraWorker]:
    workers = []
    for cam in site.cameras:
        source = None
        if cam.source is not None:
            try:
                source = open_source(cam.id, cam.source, site.resolve)
            except (FileNotFoundError, NotImplementedError) as exc:
                log.error("%s", exc)
                worker = CameraWorker(cam.id, None)
                worker.error = str(exc)
                workers.append(worker)
                continue
        workers.append(CameraWorker(cam.id, source))
    return workers


class EdgeService:
    def __init__(self, settings: EdgeSettings) -> None:
        self.settings = settings
        self.site = load_site(settings.site)
        self.workers = build_workers(self.site)

    def run(self, stop: threading.Event) -> None:
        with open_session(self.settings.zenoh) as session:
            status_pubs = {w.camera_id: session.declare_publisher(keys.camera_status(self.site.id, w.camera_id))
                           for w in self.workers}  # fmt: skip
            for w in self.workers:
                w.start(stop)
            presence = declare_presence(session, scope=self.site.id, service="edge-perception", version=__version__)
            log.info("edge-perception running for site %s with cameras %s", self.site.id, [w.camera_id for w in self.workers])
            try:
                while not stop.wait(self.settings.status_period_s):
                    for w in self.workers:
                        status_pubs[w.camera_id].put(w.status(self.site.id, self.settings.camera_timeout_s).to_wire())
            finally:
                presence.undeclare()
