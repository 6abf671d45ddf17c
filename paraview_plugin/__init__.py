"""The meshcad ParaView plugin, shipped as data: ``meshcad_plugin.py`` (the plugin, loaded
by ParaView, the only module of ours that imports paraview), the ``getargspec`` shim
``sitecustomize.py``, the ``env.sh.in`` template and ``examples/``. ``meshcad
paraview-setup`` copies them into place; nothing here is imported by meshcad itself."""
