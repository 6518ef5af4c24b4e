"""The optimisation (paper 4.5): the loop (:mod:`.loop`) with its optimiser (:mod:`.adam`),
when the sketch is done (:mod:`.settling`), augmented views (:mod:`.augment`), checkpoints
(:mod:`.checkpoint`), torch's threads (:mod:`.threads`) and the per-frame ablation
(:mod:`.per_frame`)."""
