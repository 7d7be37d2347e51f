"""What ships inside every FMU: the base slave, the native plan, the loader.

Bundled by ``railcart build`` as ``railcart_<tag>.runtime`` beside the physics
the model needs; imports only ``railcart.physics`` and the standard library.
"""
