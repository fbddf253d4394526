"""Session recording: the recorder, offline reprojection, exports, the listing.

What the dashboard (and any other caller) uses -- all thread-safe unless noted::

    from app.recording.recorder import Recorder, RecorderStatus, default_recording_path
    from app.mcapfile.metadata import SessionInfo
    from app.mcapfile.reader import load_recording, recording_info, Recording
    from app.streams.sources.recording import ReplaySource  # source kind "recording"
    from app.recording.reprojection import reproject        # offline, another synergy
    from app.recording.export import export_recording       # csv | npz
    from app.mcapfile.errors import RecordingError          # FdmsRuntimeError (exit 1)
    from app.mcapfile.errors import RecordingRefusedError, CorruptRecordingError  # FdmsError

Record button
-------------
``recorder = Recorder()`` once per server. Start::

    path = recorder.start(None, SessionInfo(name="session", source=str(spec),
                          scene=scene, synergy=sw.active.name, pcs=sw.pcs,
                          calibration_yaml=..., retarget_yaml=...,   # optional text
                          database=db, database_path=args.db))      # None: embedded
    # path None -> recordings/<UTC timestamp>-<name>.mcap (directory= to change)
    # raises RecordingError (one line, a runtime failure) for a full disk, and
    # RecordingRefusedError (bad input) for a path that cannot be a file and, with
    # overwrite=False, for an existing path. With a scene, the recording also gets
    # /scene and /tf, so Foxglove shows the hand in 3D

In the live loop replace ``pipeline.run(source)`` with
``recorder.process(pipeline, source)``: identical outputs; while recording it also
records every raw sample, calibrated glove angles, the retargeted posture (ghost),
the projected target and the coordinates, plus every switcher event (synergy or
phase switch, M/F toggle, PC count -- read from ``switcher.events``, nothing to call)
and each glove layout's calibration and retargeting map. Switch the synergy while
holding ``pipeline.lock`` (as B's pipeline asks) so switches land in order. Also::

    recorder.record_sim(sim.snapshot(), ee_body=flange_body_id)  # ~30-100 Hz is fine
    recorder.record_event("source_change", text=str(spec), source=str(spec))
    recorder.record_event("task_success", text=task.text, task=task.name)
    recorder.record_event("note", text="anything")          # EVENT_TYPES in mcapfile/schemas.py
    # an event's t is seconds since the recording started (set by the recorder); a
    # producer's own time goes in the detail: stream_t= (sample clock), sim_t=

Each call costs the live loop a ``time.time_ns()`` and a queue put; the recorder's
thread encodes and writes, and flushes every 50 ms (kill -9 loses <= 100 ms). All
``record_*`` are no-ops while not recording. Stop: ``status = recorder.stop()``.
``recorder.status`` -> ``RecorderStatus(recording, path, started_at_ns, elapsed_s,
messages, bytes, dropped, error)``; ``status.text`` is a ready status line such as
``REC 01:23 · 4.2 MB · recordings/...``. ``recorder.error`` is set (and recording
stops) when the disk fills mid-session; the file stays readable up to the last flush.

Live Foxglove view
------------------
``live = FoxgloveLive(host, port, scene=scene); live.start()`` (``live_foxglove.py``;
the ``[foxglove]`` extra) publishes the same channels live. It is a ``ChannelFeed``
(``feed.py``) like the recorder, so it takes the same ``record_*`` calls;
``Feeds(recorder, live)`` feeds both from one live loop (``feeds.process(pipeline,
source)`` runs the pipeline once). ``live.stop()`` closes it.

Sessions list, download, upload
-------------------------------
``from app.recording.listing import list_sessions, save_upload``.
``list_sessions("recordings")`` -> newest first ``SessionListing(path, name, bytes,
modified, messages, start_ns, duration_s, recovered, problem)``; reads no payloads,
and a damaged file is listed with its one-line ``problem``. Download: serve the file
bytes as-is (``application/octet-stream``, it is MCAP). Upload:
``save_upload(data, filename, "recordings")`` -> the stored path, or
``CorruptRecordingError`` (one line, file not kept) for a foreign/corrupt file.
``recording_info(path)`` is the ``fdms info --format json`` document (every channel,
an empty one with ``messages`` 0 and null log times).

Replay timeline (Source panel)
------------------------------
``src = open_source("recording:PATH")`` (options ``?speed=2&loop=1``) returns a
``ReplaySource``, a ``QueueSource`` like any other; build its pipeline with
``Pipeline.for_source(src, switcher, retarget=src.retarget)`` so the recorded
calibration and map are used, and the current synergy re-projects the recorded
motion. Controls: ``src.play()``, ``src.pause()``, ``src.playing``,
``src.seek(seconds)``, ``src.step(n=1)`` (pauses, emits the next/previous sample),
``src.speed = 0.25..4`` (FdmsError outside), ``src.loop = True``, ``src.position``,
``src.duration`` (s), ``src.index`` / ``src.n_samples``,
``src.timeline_events()`` -> ``[(seconds, event)]`` for slider markers,
``src.recording.recovered`` (show "recovered from a truncated file").
Ghost hand "as recorded": ``src.recorded_frame()`` -> ``RecordedFrame(index, t,
target, posture, coords, synergy, pcs)`` for the last emitted sample.

Reading
-------
``rec = load_recording(path)``: ``rec.recovered`` / ``rec.problem``,
``rec[topic]`` -> ``ChannelData`` with ``log_time`` (int64 ns since the Unix epoch),
``columns`` (numpy per field, vectors as (n, k)), ``messages`` (dicts),
``dataframe()`` (pandas, optional); ``rec.events``, ``rec.metadata``,
``rec.attachments``. Topics and schemas: ``app/mcapfile/schemas.py``.
"""
