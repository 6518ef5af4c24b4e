"""The files ``dmt run`` writes into its output folder, named once for every reader (the
report, evaluation, ``dmt batch``). Importing this module imports nothing else."""

ANIMATION_NAME = "animation.dmt"
TRACKS_NAME = "tracks.npz"
RECORD_NAME = "run.json"
CHECKPOINT_NAME = "checkpoint.npz"
MASKS_NAME = "masks.npz"
