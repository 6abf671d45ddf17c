"""Write ``bracket.pvsm``: the L-bracket sample through Meshcad Reconstruct, coloured by
the fit's deviation, with a colour bar in millimetres.

    source DIR/env.sh            # from `meshcad paraview-setup --prefix DIR`
    pvpython paraview_plugin/examples/bracket_state.py [OUT.pvsm]

Open the state in ParaView with File > Load State, choosing "Search files under
specified directory" and the repository's ``sample_data/`` folder (the state names the
sample by its file name only, so it opens from any checkout). The GUI test loads it the
same way and takes the README's screenshot from it.
"""

import os
import sys

from paraview import simple

HERE = os.path.dirname(os.path.abspath(__file__))
SAMPLE = "l_bracket_tet4.msh"
#: The colour bar: a fixed format, so that the range reads 0.0000 to 0.0134 (mm), not
#: 1.3e-08 beside 0.013.
LABEL_FORMAT = "%-#.4f"


def build(sample):
    """The pipeline and view of the state, on ``sample`` (a path)."""
    if not hasattr(simple, "MeshcadReconstruct"):
        simple.LoadPlugin(os.path.join(os.path.dirname(HERE), "meshcad_plugin.py"))
    reader = simple.MeshcadFEReader(registrationName=SAMPLE, FileName=sample)
    fit = simple.MeshcadReconstruct(registrationName="Meshcad Reconstruct", Input=reader)
    fit.UpdatePipeline()
    view = simple.GetActiveViewOrCreate("RenderView")
    view.ViewSize = [1024, 768]
    view.OrientationAxesVisibility = 1
    display = simple.Show(fit, view)  # coloured by fit_deviation, the active scalars
    simple.ColorBy(display, ("POINTS", "fit_deviation"))
    display.RescaleTransferFunctionToDataRange(True, False)
    lut = simple.GetColorTransferFunction("fit_deviation")
    bar = simple.GetScalarBar(lut, view)
    bar.Title = "fit deviation"
    bar.ComponentTitle = "(mm)"
    bar.AutomaticLabelFormat = 0
    bar.LabelFormat = LABEL_FORMAT
    bar.RangeLabelFormat = LABEL_FORMAT
    display.SetScalarBarVisibility(view, True)
    # From the front, right and above the part's centre, the whole part in view.
    b = fit.GetDataInformation().GetBounds()
    centre = [(b[0] + b[1]) / 2, (b[2] + b[3]) / 2, (b[4] + b[5]) / 2]
    view.CameraFocalPoint = centre
    view.CameraPosition = [centre[0] + 1.0, centre[1] - 1.6, centre[2] + 1.0]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.ResetCamera(False)
    simple.Render(view)
    return fit, view


def main(argv):
    out = argv[0] if argv else os.path.join(HERE, "bracket.pvsm")
    sample = os.path.join(os.path.dirname(os.path.dirname(HERE)), "sample_data", SAMPLE)
    build(sample)
    simple.SaveState(out)
    # The sample by its name alone: Load State's "Search files under specified
    # directory" finds it in any checkout's sample_data/.
    with open(out) as f:
        text = f.read()
    with open(out, "w") as f:
        f.write(text.replace(os.path.abspath(sample), SAMPLE))
    print(out)


if __name__ == "__main__":
    main(sys.argv[1:])
