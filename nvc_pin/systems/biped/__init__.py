"""The three-link biped of Section V-B: its model and problem (:mod:`.model`) and the start-up kick search (:mod:`.startup`)."""
