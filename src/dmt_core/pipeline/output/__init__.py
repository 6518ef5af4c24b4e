"""What a run writes: the exports (:mod:`.export`), the run folder's file names and saved masks
(:mod:`.run_folder`) and the memory peaks it records (:mod:`.memory`)."""
