"""The values dmt passes between plugins and their files: a clip and its frame range, tracks,
the sketch animation, and the readers and atomic writers of the files they live in."""
