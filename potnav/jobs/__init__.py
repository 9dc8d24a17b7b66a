"""The jobs of the ``potnav`` CLI as Python functions, one module per job: :mod:`.plan`
(field, plan, run, sweep, minima), :mod:`.compare` (the field kinds, the kappa sweep),
:mod:`.planners` (every planner side by side), :mod:`.learn` (train, evaluate), :mod:`.arm`
(joint against task space, the C-space), :mod:`.demo` (the gallery), and :mod:`.common`
(what they share). Call them through :mod:`potnav.pipeline`."""
