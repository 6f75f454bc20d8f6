"""The web console: a page that shows the gimbal live and steers it through a virtual ball.

``bridge run --web [HOST:]PORT`` serves it (:mod:`bridge.cli._web_opts` adds the option;
:mod:`bridge.frontends.web.server` is the aiohttp server, imported only when a console starts). The page
and its assets are in ``bridge/frontends/web/static/`` and ship inside the package. ``docs/web.md``
describes the page, its WebSocket messages and the measured figures; ``docs/SECURITY.md`` (Web console)
the access rules.

A front end: it talks to the loop through the daemon's command layer and telemetry only.
"""
