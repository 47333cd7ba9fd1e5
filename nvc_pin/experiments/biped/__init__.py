"""Biped experiments: walks (:mod:`.walk`), the push map (:mod:`.pushes`), standing starts (:mod:`.starts`)."""
