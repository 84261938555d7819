"""Colour: transfer functions, colour spaces, image metrics, ParaView colormap files."""
