"""Legged experiments: a task on a plant (:mod:`.setup`), random pushes and the push map (:mod:`.pushes`),
and what a recording draws (:mod:`.display`)."""
