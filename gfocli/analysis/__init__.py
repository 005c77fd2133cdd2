"""What gfocli says about a grasp beyond its forces: the exact feasibility margins, the ``--find`` design
search, the contacts' drift on the object and which hand carries what."""
