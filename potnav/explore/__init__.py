"""``potnav explore``: the field in the browser, a world to edit by dragging.

:mod:`potnav.explore.session` computes (no browser, no Bokeh: the request handlers),
:mod:`potnav.explore.app` is the page (Bokeh), :mod:`potnav.explore.server` serves it on
127.0.0.1.
"""
