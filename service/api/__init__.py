"""The API routers, one module per resource; ``service.app.create_app`` wires them."""
