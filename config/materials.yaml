# Material presets for gib_ros (loaded by gib_ros.core.material.load_material_presets).
#
# Fields (degrees at this interface, SI units otherwise):
#   angle_of_repose_deg  slope (from horizontal) a pile keeps at rest (§III.C "angle of repose")
#   friction_angle_deg   tilt of the bottom past which the GIB slides over it (§II.B)
#   bulk_density         kg/m^3, for masses and the potential energy
#   viscosity            relative resistance to flow, 1 = a dry free-flowing grain; sets the
#                        default of the proposed model's steps (§III.B): round(4 * viscosity)
#   sources              where each value comes from; "estimate" where no measurement was found
#
# Numbers marked "estimate" are our choices, not measurements. See shared paper notes,
# "Material data (public figures)".
fried_rice:
  angle_of_repose_deg: 40.0
  friction_angle_deg: 18.0
  bulk_density: 550.0
  viscosity: 3.0
  sources:
    angle_of_repose_deg: "estimate: cooked/fried rice is cohesive, so steeper than dry rice (26.6-41 deg); no measured value found"
    friction_angle_deg: "estimate: oiled steel skillet; the paper's fried rice slides once the skillet is tilted"
    bulk_density: "estimate: loose cooked rice, lighter than milled rice (about 800 kg/m^3)"
    viscosity: "estimate: cohesive grains collapse slowly (paper Figs. 19, 20: the collapse speed is a material property)"
dry_rice:
  angle_of_repose_deg: 26.6
  friction_angle_deg: 20.0
  bulk_density: 800.0
  viscosity: 1.0
  sources:
    angle_of_repose_deg: "milled rice, about 26.6 deg (public figure, shared paper notes)"
    friction_angle_deg: "estimate: rice on steel; below the angle of repose"
    bulk_density: "milled rice, about 800 kg/m^3 (public figure, shared paper notes)"
    viscosity: "estimate: free-flowing dry grain is the unit"
sand:
  angle_of_repose_deg: 32.0
  friction_angle_deg: 24.0
  bulk_density: 1500.0
  viscosity: 0.75
  sources:
    angle_of_repose_deg: "dry sand, about 32 deg (public figure; Kim et al. 2019 use 29)"
    friction_angle_deg: "estimate: dry sand on steel"
    bulk_density: "dry sand, 1300 to 1600 kg/m^3 (public figure); the middle of the range"
    viscosity: "estimate: dry sand flows a little faster than rice"
sugar:
  angle_of_repose_deg: 35.0
  friction_angle_deg: 25.0
  bulk_density: 850.0
  viscosity: 1.0
  sources:
    angle_of_repose_deg: "estimate: granulated sugar, commonly quoted between 30 and 38 deg"
    friction_angle_deg: "estimate: sugar on steel"
    bulk_density: "estimate: granulated sugar, commonly quoted 800 to 880 kg/m^3"
    viscosity: "estimate: free-flowing dry crystals"
