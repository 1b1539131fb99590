# open_leg: nothing in the way of a 40 m leg north at 2 m: bench/sitl.py flies its kill -9
# flights at cruise here (3 and 4 m/s), away from anything that would stop them first.
name: open_leg
home: {lat_deg: 45.0628, lon_deg: 7.6590, alt_m: 240.0}
floor: true
ceiling_m: null
obstacles: []
