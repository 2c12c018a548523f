"""Candidate generation (shape, contacts, couples) against voxel pitch and ray count."""

from __future__ import annotations

import time

import numpy as np

from drake_grasp.contacts import sample_contacts
from drake_grasp.couples import find_couples
from drake_grasp.paths import MODELS_DIR
from drake_grasp.shape import analyze_object

OBJECTS = ("bottle", "box", "ball", "mug")


def _once(path, pitch, beta):
    t0 = time.perf_counter()
    shape = analyze_object(path, pitch=pitch)
    t1 = time.perf_counter()
    contacts = sample_contacts(shape, beta_step_deg=beta)
    t2 = time.perf_counter()
    search = find_couples(contacts, max_cone_deg=5.0)  # as the planner's default
    t3 = time.perf_counter()
    return shape, contacts, search, (t1 - t0, t2 - t1, t3 - t2)


def run(repeat: int = 5, probe=None) -> list:
    rows = []
    for name in OBJECTS:
        path = MODELS_DIR / "objects" / f"{name}.obj"
        at = probe.read(f"candidates {name}") if probe else None
        for pitch, beta in [(None, 5.0), (0.001, 5.0), (0.002, 5.0), (0.005, 5.0), (None, 10.0), (None, 2.5)]:
            _once(path, pitch, beta)  # warm caches (Embree scene, imports)
            times = np.array([_once(path, pitch, beta)[3] for _ in range(repeat)])
            shape, contacts, search, _ = _once(path, pitch, beta)
            med = np.median(times, axis=0) * 1000
            rows.append(
                {
                    "object": name,
                    "pitch_mm": shape.pitch * 1000,
                    "rays": int(contacts.hit.size),
                    "default": pitch is None and beta == 5.0,
                    "shape_ms": med[0],
                    "contacts_ms": med[1],
                    "couples_ms": med[2],
                    "total_ms": med.sum(),
                    "fitting": len(search.fitting),
                    "probe": at,
                }
            )
            label = f"{name:<7} pitch {shape.pitch * 1000:.2f} mm rays {contacts.hit.size}"
            print(f"  candidates {label}: {med.sum():.1f} ms", flush=True)
    return rows
