"""Where the strokes start (paper 4.3-4.4): the motion-aware density, strokes on sampled tracks
with fitted trajectories (:mod:`.initialise`), and the frames' shape drawings they start from
and are compared with (:mod:`.drawing`)."""
