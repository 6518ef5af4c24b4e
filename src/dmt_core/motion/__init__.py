"""The maths of strokes that move: trajectory bases and their fits, cubic Bezier weights, the
canvas's box and its path over a clip, and the density strokes start from."""
