"""One gateway's farm link: its recorder (what goes into the outbox, with the sprayer's id and
job) and its publisher (the outbox to the broker), on one logbook file. The gateway service
makes one; a script that plays many sprayers makes one per sprayer, each on its own file."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from gateway.farmlink.messages import Job
from gateway.farmlink.publisher import Publisher, PublisherSettings
from gateway.farmlink.recorder import FarmRecorder, last_job
from gateway.logbook import Logbook


@dataclass(frozen=True)
class FarmOptions:
    """What `sprayer gateway --farm URL --sprayer-id ID [--block B --product P] [--farm-ca PEM]` asks for."""
    url: str                        # mqtt[s]://[NAME@]HOST[:PORT]; NAME's password from $SPRAYER_FARM_PASSWORD
    sprayer: str
    job: Job | None = None          # None: the last job set on this gateway (its command log)
    settings: PublisherSettings = PublisherSettings()
    ca_file: Path | None = None     # the CA of an mqtts:// broker (default: the system's)


class FarmLink:
    def __init__(self, logbook_path: Path | str, options: FarmOptions, alarm_bits: Mapping[str, int], *,
                 status: Callable[[], Mapping[str, Any]] | None = None):
        self.logbook_path = Path(logbook_path)
        self.recorder = FarmRecorder(options.sprayer, alarm_bits)
        book = self.logbook()
        try:
            job = options.job if options.job is not None else last_job(book.db)
        finally:
            book.close()
        self.recorder.set_job(job or Job())
        self.publisher = Publisher(self.logbook_path, self.recorder, options.url, status=status,
                                   settings=options.settings, ca_file=options.ca_file)

    @property
    def epoch(self) -> str:
        return self.publisher.epoch

    def logbook(self) -> Logbook:
        """A logbook on this link's file whose records and commands also go into the outbox
        (one per thread: sqlite connections stay in the thread that made them)."""
        return Logbook(self.logbook_path, farm=self.recorder)

    def start(self) -> "FarmLink":
        self.publisher.start()
        return self

    def stop(self) -> None:
        self.publisher.stop()

    def state(self) -> dict[str, Any]:
        """For the gateway's status (`farm_link`): state, backlog, last_ack_at, broker, error, sent."""
        return self.publisher.state()
