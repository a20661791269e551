"""Generated engines: a diagram's step (``cosim.engines.step``) and its blocks' cse'd
equations (``lowering``) printed as one C loop (``c``) or one Python function (``python``),
cached on disk under a key of the diagram's structure (``model``)."""
