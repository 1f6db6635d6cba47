"""The application layer: ``solve`` (the cheapest model that meets a tolerance), ``sweep``
(many members on dask), ``plotting`` and the command line (``cli``).  The only layer that
knows every model.
"""
