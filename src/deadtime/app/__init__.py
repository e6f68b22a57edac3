"""deadtime app: an interactive tuner in the browser (``docs/app.md``)."""
