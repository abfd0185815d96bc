# turbine-gamma model parameters (defaults reproduce the paper).
/**:
  ros__parameters:
    # Rotor radius r_T [m] (Table I).
    rotor_radius: 40.0
    # Air density ρ [kg/m³] (Table I).
    air_density: 1.293
    # Gear ratio g_r [1], ω_M = g_r ω_T (Table I).
    gear_ratio: 1.0
    # Total drive-train inertia Θ [kg m²], machine side. Not given by the paper: the NREL 5-MW rotor and generator inertia scaled by r⁵ to r = 40 m. Only transients depend on it.
    inertia: 4500000.0
    # Cut-in wind speed [m/s]: regime II starts here, (16)–(17).
    cut_in_wind_speed: 4.0
    # Nominal wind speed v_nom [m/s]: regime III starts here, (17)–(18).
    rated_wind_speed: 11.0
    # Cut-out wind speed [m/s]: regime IV starts here, (18)–(19).
    cut_out_wind_speed: 25.0
    # Nominal turbine power p_T,nom [W] (the paper's "2 MW WTS").
    rated_power: 2000000.0
    # If true, p_T,nom = c*_P,opt · p_W(v_nom) (1.9083 MW by default: no power jump at v_nom) instead of `rated_power`.
    rated_power_from_cp: false
    # Feed-in tariff [€/kWh] (Table I).
    tariff_eur_per_kwh: 0.08
    # c_P(λ, β) surface: empty for the paper's c_P,2 (Slootweg 2003), else the path of a table (ROSCO Cp_Ct_Cq.txt, or a matrix with rows λ and columns β).
    cp_table: ""
    # Lowest pitch angle [°], where the search for β_opt starts.
    pitch_min_deg: 0.0
    # Highest pitch angle [°] the search for β_opt and the ideal pitch may use.
    pitch_max_deg: 45.0
    # Regime-III torque law: `constant-torque` (14) or `constant-power` (Remark III.2).
    regime3_law: "constant-torque"
    # Controller period T_s [s] (dynamic method); the reference is held in between.
    control_period: 1.0
    # RK4 sub-steps of the plant per control period (dynamic method). One is enough at T_s = 1 s: the drive train's time constant is 8 s or more (two change the year's energy by less than 10⁻⁶).
    plant_substeps: 1
    # Skip to the next wind change once the loop has settled (dynamic method).
    fast_forward: true
    # Settling tolerance of the fast-forward: relative change of ω_M over one control period, and relative torque imbalance.
    fast_forward_tolerance: 1e-6
    # The converter's current limit as a torque [1, relative to the rated generator torque]: a compensating controller (`compensate`) never asks for more than `max_torque_pu · m_M,nom`.
    max_torque_pu: 1.1
