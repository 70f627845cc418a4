"""The commands of ``meshlevel``, by name: where each is defined and its line in ``meshlevel --help``.

The command group (main.Group) loads a command's module only when that command runs or shows its
own help, so that ``meshlevel --help`` and ``--version`` import neither numpy nor the library; each
command module imports what it runs at its top.
"""

#: name -> (module, attribute, the one-line summary ``meshlevel --help`` lists)
COMMANDS = {
    "batch": ("meshlevel_cli.batch", "batch", "Run smooth or convert over many inputs, on local cores or a Dask "
              "cluster, resuming like make."),
    "compare": ("meshlevel_cli.compare", "compare", "Compare a field of A with B (meshes or data files on the same "
                "vertices)."),
    "convert": ("meshlevel_cli.convert", "convert", "Convert a mesh with per-vertex fields into a narrow-band level "
                "set, or a level set back into a mesh."),
    "gradient": ("meshlevel_cli.retinotopy", "gradient", "The intrinsic gradient per vertex (#V by 3, tangent to the "
                 "surface)."),
    "info": ("meshlevel_cli.info", "info", "Describe a mesh: counts, components, Euler characteristic and the "
             "defects the operators are sensitive to."),
    "noise": ("meshlevel_cli.noise", "noise", "Add reproducible Gaussian noise to a field of INPUT; write OUTPUT."),
    "render": ("meshlevel_cli.render", "render", "Draw fields of INPUT (meshes, or level sets through their "
               "surface) to a PNG, or frames to a GIF."),
    "smooth": ("meshlevel_cli.smooth", "smooth", "Smooth fields of INPUT and write OUTPUT."),
    "vfs": ("meshlevel_cli.retinotopy", "vfs", "The visual field sign per vertex: sin of the angle from the polar "
            "angle's gradient to the eccentricity's."),
}
