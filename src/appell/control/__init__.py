"""Control with the derived model: references, controllers, closed loops, studies."""
