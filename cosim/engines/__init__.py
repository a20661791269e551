"""The engines that run a diagram, and the one place that chooses between them (``choose``).

``step`` describes the fixed-step communication step once; ``interpreted`` (the reference
semantics) executes that description block by block; ``codegen`` prints it as C (``c``) or as
Python (``python``) over the lowered block equations; ``hybrid`` steps held external blocks
around or inside the compiled loop; ``batch`` runs variants side by side."""
