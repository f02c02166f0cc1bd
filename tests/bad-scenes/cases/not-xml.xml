This is a scene, honest.
width = 4
