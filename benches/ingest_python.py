#!/usr/bin/env python3
"""The official Python MCAP reader decoding a ROS 2 recording, for comparison
with `cargo bench --bench ingest`: prints messages decoded, seconds, messages
per second and peak memory (pip install mcap mcap-ros2-support).

Usage: ingest_python.py RECORDING.mcap
"""
import resource, sys, time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

start = time.perf_counter()
n = 0
joint_states = 0
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, msg in reader.iter_decoded_messages():
        n += 1
        if channel.topic == "/joint_states":
            joint_states += 1
elapsed = time.perf_counter() - start
# VmHWM is this process's own high-water mark; ru_maxrss would carry over the
# resident size of the benchmark that started it (Linux keeps it across exec).
peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
try:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                peak_mb = int(line.split()[1]) / 1024
except OSError:
    pass
print(f"python: {n} messages ({joint_states} JointState) in {elapsed:.2f} s: "
      f"{n / elapsed:.0f} messages/s, {joint_states / elapsed:.0f} JointState/s, peak RSS {peak_mb:.0f} MB")
