"""torch -> ONNX exporters for cdplan's decision module (needs the ``[train]`` extra)."""
