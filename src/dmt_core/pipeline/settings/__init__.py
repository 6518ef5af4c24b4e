"""What a run is asked to do: its settings declared once (:mod:`.run_config`), ``dmt run``'s
options as plain values (:mod:`.vocabulary`), the presets beneath them (:mod:`.presets`), the
plugins a run composes and their defaults (:mod:`.run_plugins`), and the one resolve from
layers of plain values to all of them (:mod:`.selection`)."""
